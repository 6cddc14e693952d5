//! Prints the humanoid's layout and a few measured numbers:
//! `cargo run -p sim --release --example humanoid_info`.

use sim::mujoco_rs::prelude::*;
use sim::{Humanoid, SimError};

fn main() -> Result<(), SimError> {
    let h = Humanoid::new()?;
    println!(
        "humanoid3d: nq {} nv {} nu {}, dt {:.6} s, mass {:.3} kg, standing root height {:.4} m",
        h.nq(),
        h.nv(),
        h.nu(),
        h.timestep(),
        h.total_mass(),
        h.standing_root_height()
    );
    println!(
        "{:<15} {:>8} {:>8} {:>10}",
        "joint", "qpos", "qvel", "actuators"
    );
    for j in h.joints() {
        println!(
            "{:<15} {:>8} {:>8} {:>10}",
            j.joint.name(),
            format!("{:?}", j.qpos),
            format!("{:?}", j.qvel),
            format!("{:?}", j.actuators)
        );
    }

    // PD on the zero pose for 5 s.
    let mut data = h.new_data();
    let mut lowest = f64::INFINITY;
    for _ in 0..600 {
        data.ctrl_mut().fill(0.0);
        data.step();
        lowest = lowest.min(data.qpos()[2]);
    }
    println!(
        "PD, zero targets, 5 s: lowest root height {lowest:.4} m, final {:.4} m",
        data.qpos()[2]
    );

    // Passive: actuation off.
    let mut passive = h.clone();
    passive.model_mut().opt_mut().disableflags |= MjtDisableBit::mjDSBL_ACTUATION as i32;
    let mut data = passive.new_data();
    for _ in 0..1200 {
        data.step();
        if passive.non_foot_ground_contact(&data) {
            let names: Vec<_> = passive
                .ground_contact_bodies(&data)
                .into_iter()
                .filter_map(|b| passive.body_name(b))
                .collect();
            println!(
                "passive: first non-foot ground contact at {:.3} s ({names:?})",
                data.time()
            );
            break;
        }
    }

    // Speed of the physics step alone.
    let mut data = h.new_data();
    let start = std::time::Instant::now();
    let steps = 12_000;
    for _ in 0..steps {
        data.step();
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{steps} steps in {secs:.3} s: {:.0} steps/s on one thread",
        steps as f64 / secs
    );
    Ok(())
}
