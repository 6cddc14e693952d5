<!--
  DeepMimic's humanoid3d character for MuJoCo, written for the stride project from the facts in
  DeepMimic's data/characters/humanoid3d.txt and data/controllers/humanoid3d_ctrl.txt
  (xbpeng/DeepMimic, MIT licence; see assets/ATTRIBUTION.md). Not a copy of any DeepMimic file.

  Frames. DeepMimic is Y-up, faces +X, right side +Z; MuJoCo is Z-up. A DeepMimic position
  (x, y, z) is the MuJoCo position (x, -z, y), a quaternion (w, x, y, z) is (w, x, -z, y), so the
  character faces +x with its left side at +y. A rotation by theta about DeepMimic +Z is a
  rotation by theta about MuJoCo axis (0, -1, 0).

  Joints (qpos order = body order below = actuator order):
    root            free joint, qpos 0..7 (x y z, quaternion w x y z), qvel 0..6
    chest_x/y/z     qpos 7..10      neck_x/y/z           qpos 10..13
    right_shoulder  qpos 13..16     right_elbow          qpos 16
    left_shoulder   qpos 17..20     left_elbow           qpos 20
    right_hip       qpos 21..24     right_knee           qpos 24
    right_ankle     qpos 25..28
    left_hip        qpos 28..31     left_knee            qpos 31
    left_ankle      qpos 32..35
  (qvel index = qpos index - 1 for every hinge.)

  Each DeepMimic spherical joint is three hinges about the body's +x, +y, +z axes, in that order.
  MuJoCo applies a body's joints one after the other, each about the frame the previous ones
  produced, so the joint rotation is
      q = qx(a) * qy(b) * qz(c)      (intrinsic x-y-z Euler angles a, b, c)
  in the MuJoCo frame; it is singular at b = +-pi/2. Knees and elbows are single hinges about
  (0, -1, 0), with DeepMimic's angle unchanged. The wrists are fixed (bodies with no joint).

  Limits. DeepMimic's LimLow/LimHigh 0, 1, 2 bound rotations about its x, y, z axes; here x keeps
  its range, DeepMimic y (up) becomes the z hinge, and DeepMimic z (right) becomes the y hinge
  with the range negated and swapped, since MuJoCo +y is DeepMimic -z.

  Control. `position` actuators (PD targets in radians) with kp = DeepMimic Kp; the derivative
  term is joint damping = DeepMimic Kd (integrated implicitly by the Euler integrator);
  forcerange = DeepMimic TorqueLim, with forcelimited="false": stride's environment bounds the
  whole PD torque kp(target - q) - kd qdot by it, as DeepMimic does, by moving the target each
  physics step (MuJoCo's own clamp would bound the proportional part alone and leave the
  damping unbounded). No `stiffness` (it would be a passive spring to zero). Controls are
  unbounded: the trainer decides how targets are limited.

  Contacts. Only body-versus-floor contacts are generated: body geoms have contype 1 and
  conaffinity 0, the floor has both 1.

  Mass. Geom masses are DeepMimic's body masses (45 kg in total); inertia follows from the
  shapes. Shapes: DeepMimic's Param0 of spheres and capsules is the diameter, a capsule's
  Param1 is the distance between its end-cap centres, a box's Params are full extents.
-->
<mujoco model="humanoid3d">
  <compiler angle="radian" autolimits="true"/>
  <!-- 1/120 s: 60 Hz frames with 2 physics substeps. Euler is implicit in joint damping
       (implicitfast takes the same steps here, a little slower). MuJoCo's Newton solver
       converges in 1-2 iterations on these few foot contacts, so its warm start and island
       discovery (one kinematic tree is at most one island) are overhead: off, Env::step is
       1.16x faster and the accelerations are the same to 1e-14. PGS with 10 iterations
       steps 1.2x faster again and tracks the clips as well over a second; one run trained
       with it imitates as well (docs/learning.md row 22); it is not the default until more do.
       crates/sim/benches/physics_settings.rs measures each option. -->
  <option timestep="0.008333333333333333" integrator="Euler">
    <flag island="disable" warmstart="disable"/>
  </option>

  <default>
    <joint type="hinge" armature="0.01"/>
    <geom contype="1" conaffinity="0" condim="3" friction="1 0.005 0.0001"
          rgba="0.4706 0.549 0.6863 1"/>
    <position forcelimited="false"/>
    <!-- PD gains and torque limits per DeepMimic joint (Kp, Kd, TorqueLim). -->
    <default class="chest">
      <joint damping="100"/>
      <position kp="1000" forcerange="-200 200"/>
    </default>
    <default class="neck">
      <joint damping="10"/>
      <position kp="100" forcerange="-50 50"/>
    </default>
    <default class="hip">
      <joint damping="50"/>
      <position kp="500" forcerange="-200 200"/>
    </default>
    <default class="knee">
      <joint damping="50" axis="0 -1 0" range="-3.14 0"/>
      <position kp="500" forcerange="-150 150"/>
    </default>
    <default class="ankle">
      <joint damping="40" armature="0.02"/>
      <position kp="400" forcerange="-90 90"/>
    </default>
    <default class="shoulder">
      <joint damping="40"/>
      <position kp="400" forcerange="-100 100"/>
    </default>
    <default class="elbow">
      <joint damping="30" axis="0 -1 0" range="0 3.14"/>
      <position kp="300" forcerange="-60 60"/>
    </default>
  </default>

  <!-- The offscreen buffer `stride render` draws into: pictures up to 1920x1080. -->
  <visual>
    <global offwidth="1920" offheight="1080"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.25 0.26 0.27" rgb2="0.32 0.33 0.34"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>
  </asset>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="0 0 1" material="grid" contype="1" conaffinity="1"/>

    <!-- Zero pose, lowest foot 0.1 mm above the floor (standing root height 0.881416 m). -->
    <body name="root" pos="0 0 0.8815">
      <freejoint name="root"/>
      <camera name="track" mode="trackcom" pos="0 -3.5 0.3" xyaxes="1 0 0 0 0 1"/>
      <geom name="root" type="sphere" size="0.09" pos="0 0 0.07" mass="6"/>

      <body name="chest" pos="0 0 0.236151">
        <joint name="chest_x" class="chest" axis="1 0 0" range="-1.2 1.2"/>
        <joint name="chest_y" class="chest" axis="0 1 0" range="-1.2 1.2"/>
        <joint name="chest_z" class="chest" axis="0 0 1" range="-1.2 1.2"/>
        <geom name="chest" type="sphere" size="0.11" pos="0 0 0.12" mass="14"/>

        <body name="neck" pos="0 0 0.223894">
          <joint name="neck_x" class="neck" axis="1 0 0" range="-1 1"/>
          <joint name="neck_y" class="neck" axis="0 1 0" range="-1 1"/>
          <joint name="neck_z" class="neck" axis="0 0 1" range="-1 1"/>
          <geom name="neck" type="sphere" size="0.1025" pos="0 0 0.175" mass="2"/>
        </body>

        <body name="right_shoulder" pos="-0.02405 -0.18311 0.2435">
          <joint name="right_shoulder_x" class="shoulder" axis="1 0 0" range="-3.14 0.5"/>
          <joint name="right_shoulder_y" class="shoulder" axis="0 1 0" range="-3.14 0.7"/>
          <joint name="right_shoulder_z" class="shoulder" axis="0 0 1" range="-1.5 1.5"/>
          <geom name="right_shoulder" type="capsule" size="0.045" fromto="0 0 -0.05 0 0 -0.23"
                mass="1.5"/>
          <body name="right_elbow" pos="0 0 -0.274788">
            <joint name="right_elbow" class="elbow"/>
            <geom name="right_elbow" type="capsule" size="0.04"
                  fromto="0 0 -0.0525 0 0 -0.1875" mass="1"/>
            <body name="right_wrist" pos="0 0 -0.258947">
              <geom name="right_wrist" type="sphere" size="0.04" mass="0.5"/>
            </body>
          </body>
        </body>

        <body name="left_shoulder" pos="-0.02405 0.18311 0.2435">
          <joint name="left_shoulder_x" class="shoulder" axis="1 0 0" range="-0.5 3.14"/>
          <joint name="left_shoulder_y" class="shoulder" axis="0 1 0" range="-3.14 0.7"/>
          <joint name="left_shoulder_z" class="shoulder" axis="0 0 1" range="-1.5 1.5"/>
          <geom name="left_shoulder" type="capsule" size="0.045" fromto="0 0 -0.05 0 0 -0.23"
                mass="1.5"/>
          <body name="left_elbow" pos="0 0 -0.274788">
            <joint name="left_elbow" class="elbow"/>
            <geom name="left_elbow" type="capsule" size="0.04"
                  fromto="0 0 -0.0525 0 0 -0.1875" mass="1"/>
            <body name="left_wrist" pos="0 0 -0.258947">
              <geom name="left_wrist" type="sphere" size="0.04" mass="0.5"/>
            </body>
          </body>
        </body>
      </body>

      <body name="right_hip" pos="0 -0.084887 0">
        <joint name="right_hip_x" class="hip" axis="1 0 0" range="-1.2 1.2"/>
        <joint name="right_hip_y" class="hip" axis="0 1 0" range="-2.57 1.57"/>
        <joint name="right_hip_z" class="hip" axis="0 0 1" range="-1 1"/>
        <geom name="right_hip" type="capsule" size="0.055" fromto="0 0 -0.06 0 0 -0.36"
              mass="4.5"/>
        <body name="right_knee" pos="0 0 -0.421546">
          <joint name="right_knee" class="knee"/>
          <geom name="right_knee" type="capsule" size="0.05" fromto="0 0 -0.045 0 0 -0.355"
                mass="3"/>
          <body name="right_ankle" pos="0 0 -0.40987">
            <joint name="right_ankle_x" class="ankle" axis="1 0 0" range="-1 1"/>
            <joint name="right_ankle_y" class="ankle" axis="0 1 0" range="-1.57 1.57"/>
            <joint name="right_ankle_z" class="ankle" axis="0 0 1" range="-1 1"/>
            <geom name="right_ankle" type="box" size="0.0885 0.045 0.0275"
                  pos="0.045 0 -0.0225" mass="1"/>
          </body>
        </body>
      </body>

      <body name="left_hip" pos="0 0.084887 0">
        <joint name="left_hip_x" class="hip" axis="1 0 0" range="-1.2 1.2"/>
        <joint name="left_hip_y" class="hip" axis="0 1 0" range="-2.57 1.57"/>
        <joint name="left_hip_z" class="hip" axis="0 0 1" range="-1 1"/>
        <geom name="left_hip" type="capsule" size="0.055" fromto="0 0 -0.06 0 0 -0.36"
              mass="4.5"/>
        <body name="left_knee" pos="0 0 -0.421546">
          <joint name="left_knee" class="knee"/>
          <geom name="left_knee" type="capsule" size="0.05" fromto="0 0 -0.045 0 0 -0.355"
                mass="3"/>
          <body name="left_ankle" pos="0 0 -0.40987">
            <joint name="left_ankle_x" class="ankle" axis="1 0 0" range="-1 1"/>
            <joint name="left_ankle_y" class="ankle" axis="0 1 0" range="-1.57 1.57"/>
            <joint name="left_ankle_z" class="ankle" axis="0 0 1" range="-1 1"/>
            <geom name="left_ankle" type="box" size="0.0885 0.045 0.0275"
                  pos="0.045 0 -0.0225" mass="1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- One actuator per hinge, in qpos order. -->
  <actuator>
    <position name="chest_x" joint="chest_x" class="chest"/>
    <position name="chest_y" joint="chest_y" class="chest"/>
    <position name="chest_z" joint="chest_z" class="chest"/>
    <position name="neck_x" joint="neck_x" class="neck"/>
    <position name="neck_y" joint="neck_y" class="neck"/>
    <position name="neck_z" joint="neck_z" class="neck"/>
    <position name="right_shoulder_x" joint="right_shoulder_x" class="shoulder"/>
    <position name="right_shoulder_y" joint="right_shoulder_y" class="shoulder"/>
    <position name="right_shoulder_z" joint="right_shoulder_z" class="shoulder"/>
    <position name="right_elbow" joint="right_elbow" class="elbow"/>
    <position name="left_shoulder_x" joint="left_shoulder_x" class="shoulder"/>
    <position name="left_shoulder_y" joint="left_shoulder_y" class="shoulder"/>
    <position name="left_shoulder_z" joint="left_shoulder_z" class="shoulder"/>
    <position name="left_elbow" joint="left_elbow" class="elbow"/>
    <position name="right_hip_x" joint="right_hip_x" class="hip"/>
    <position name="right_hip_y" joint="right_hip_y" class="hip"/>
    <position name="right_hip_z" joint="right_hip_z" class="hip"/>
    <position name="right_knee" joint="right_knee" class="knee"/>
    <position name="right_ankle_x" joint="right_ankle_x" class="ankle"/>
    <position name="right_ankle_y" joint="right_ankle_y" class="ankle"/>
    <position name="right_ankle_z" joint="right_ankle_z" class="ankle"/>
    <position name="left_hip_x" joint="left_hip_x" class="hip"/>
    <position name="left_hip_y" joint="left_hip_y" class="hip"/>
    <position name="left_hip_z" joint="left_hip_z" class="hip"/>
    <position name="left_knee" joint="left_knee" class="knee"/>
    <position name="left_ankle_x" joint="left_ankle_x" class="ankle"/>
    <position name="left_ankle_y" joint="left_ankle_y" class="ankle"/>
    <position name="left_ankle_z" joint="left_ankle_z" class="ankle"/>
  </actuator>
</mujoco>
