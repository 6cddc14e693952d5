//! Flights made physical (`sim::flight`): the backflip's reference keeps one angular momentum
//! in the air and lands as the clip does; everything outside its flight, and a clip that never
//! flies, stays the clip's.

mod common;

use sim::env::{ClipScratch, write_clip_state};
use sim::flight::{FLIGHT_HEIGHT, flights, physical_flight};
use sim::motions::SHIPPED_CLIPS;
use sim::{Clip, Humanoid};

/// The angular momentum about the centre of mass (its length) and the centre of mass of
/// `clip` at `time`, velocities by central differences over `window` seconds.
fn momentum_and_com(humanoid: &Humanoid, clip: &Clip, time: f64, window: f64) -> (f64, [f64; 3]) {
    let mut scratch = ClipScratch::new(humanoid);
    let (mut qpos, mut qvel) = (vec![0.0; humanoid.nq()], vec![0.0; humanoid.nv()]);
    write_clip_state(
        humanoid,
        clip,
        time,
        window,
        &mut scratch,
        &mut qpos,
        &mut qvel,
    );
    let mut data = humanoid.new_data();
    data.qpos_mut().copy_from_slice(&qpos);
    data.qvel_mut().copy_from_slice(&qvel);
    data.fwd_position();
    data.fwd_velocity();
    data.subtree_vel();
    let root = humanoid.root_body();
    let l = data.subtree_angmom()[root];
    (sim::math::norm(l), data.subtree_com()[root])
}

#[test]
fn the_backflips_reference_keeps_its_momentum_in_the_air_and_lands_as_the_clip_does() {
    let humanoid = Humanoid::new().unwrap();
    let clip = common::wheel_clip("backflip");
    let spans = flights(&humanoid, &clip, FLIGHT_HEIGHT);
    assert_eq!(spans.len(), 1, "{spans:?}");
    let (start, end) = spans[0];
    assert!(
        (start - 0.70).abs() < 0.01 && (end - 1.165).abs() < 0.01,
        "{spans:?}"
    );

    let (kept, report) = physical_flight(&humanoid, &clip, FLIGHT_HEIGHT);
    assert_eq!(report.len(), 1);
    let flight = &report[0];
    assert!(flight.largest_momentum_ratio > 1.6, "{flight:?}");
    assert!(flight.landing_correction < 1e-5, "{flight:?}");
    assert!(kept.source().ends_with("(its flights kept physical)"));
    assert_eq!(kept.duration(), clip.duration());
    assert_eq!(kept.loop_mode(), clip.loop_mode());

    // In the air, the angular momentum stays within 1 % of what the flight keeps (velocities
    // over 1/240 s, away from the take-off and landing kinks); the clip's moves by 76 %.
    let window = 1.0 / 240.0;
    let (mut low, mut high) = (f64::INFINITY, 0.0f64);
    let mut t = start + 2.0 * window;
    while t < end - 2.0 * window {
        let (l, com) = momentum_and_com(&humanoid, &kept, t, window);
        low = low.min(l);
        high = high.max(l);
        // The centre of mass where the clip has it.
        let (_, clip_com) = momentum_and_com(&humanoid, &clip, t, window);
        let apart = sim::math::norm(sim::math::sub(com, clip_com));
        assert!(
            apart < 1e-3,
            "at {t:.3} s the centre of mass is {apart} m off"
        );
        t += 0.01;
    }
    assert!(
        low > 0.99 * flight.momentum && high < 1.01 * flight.momentum,
        "{low:.2}–{high:.2} against {:.2}",
        flight.momentum
    );
    // The root turns otherwise than the clip's in the air, and lands and takes off as it does.
    assert!(flight.largest_difference.to_degrees() > 20.0, "{flight:?}");
    for time in [start, end] {
        let angle = kept
            .pose_at(time)
            .root_rot
            .angle_to(clip.pose_at(time).root_rot);
        assert!(angle < 1e-5, "{time}: {angle}");
    }
    // Outside the flight, the clip's own frames.
    for k in 0..=70 {
        let time = k as f64 * clip.duration() / 70.0;
        if (start - 1e-9..=end + 1e-9).contains(&time) {
            continue;
        }
        let (a, b) = (kept.pose_at(time), clip.pose_at(time));
        let (a, b) = (a.to_qpos(&humanoid), b.to_qpos(&humanoid));
        let apart = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(apart < 1e-9, "{time}: {apart}");
    }
}

#[test]
fn a_clip_that_never_flies_is_left_as_it_is() {
    let humanoid = Humanoid::new().unwrap();
    let jog = SHIPPED_CLIPS[0].clip().unwrap();
    let (kept, report) = physical_flight(&humanoid, &jog, FLIGHT_HEIGHT);
    assert!(report.is_empty());
    assert_eq!(kept, jog);
}
