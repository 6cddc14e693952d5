//! A clip's flight phases against the physics of a body in the air:
//! `cargo run -p sim --release --example clip_flight -- backflip [HEIGHT] [--physical]`.
//!
//! The clip's state (its pose and the velocities `env` starts episodes with) is set every
//! 1/240 s, and MuJoCo gives the humanoid's centre of mass and its angular momentum about it.
//! While every body is more than HEIGHT metres (default 0.1) above the floor nothing but
//! gravity acts, so a physical body keeps its angular momentum and its centre of mass falls at
//! 9.81 m/s²; a motion-capture clip need not. For each flight this prints how far the clip's
//! angular momentum moves from its value at take-off, how far its root turns in the air, and
//! how far it would turn at the clip's own rates scaled to the take-off angular momentum
//! (ω·L₀/L: the same body shapes, the momentum kept) and how far apart the two turns come,
//! and the mean vertical acceleration of its centre of mass. With `--physical` it measures the
//! clip with its flights made physical (`sim::flight::physical_flight`) instead, after what
//! that changed.

use sim::env::{CLIP_VELOCITY_WINDOW, ClipScratch, write_clip_state};
use sim::{Humanoid, Resolver};

/// Where the flight began and what it has gathered so far.
struct Flight {
    start: f64,
    momentum_at_take_off: f64,
    largest_momentum: f64,
    smallest_momentum: f64,
    turned: f64,
    turned_with_momentum_kept: f64,
    /// The largest difference between the two turns so far.
    largest_lag: f64,
    vertical_velocity_at_take_off: f64,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let physical = args.iter().any(|a| a == "--physical");
    let mut args = args.into_iter().filter(|a| a != "--physical");
    let name = args.next().unwrap_or_else(|| "backflip".to_owned());
    let height: f64 = args
        .next()
        .map_or(0.1, |h| h.parse().expect("HEIGHT in metres"));
    let humanoid = Humanoid::new().expect("the humanoid");
    let mut clip = Resolver::from_env()
        .resolve(&name, &mut |notice| eprintln!("{notice}"))
        .expect("the clip")
        .clip;
    if physical {
        let (kept, flights) = sim::flight::physical_flight(&humanoid, &clip, height);
        for f in flights {
            println!(
                "made physical: {:.3}–{:.3} s, {:.1} kg·m²/s kept in the air against the \
                 clip's {:.1} at take-off (a difference of {:.1}; the clip's up to {:.2}× its \
                 take-off's), landing left {:.2}° off, the root up to {:.1}° from the clip's",
                f.start,
                f.end,
                f.momentum,
                f.momentum_at_take_off,
                f.momentum_change,
                f.largest_momentum_ratio,
                f.landing_correction.to_degrees(),
                f.largest_difference.to_degrees()
            );
        }
        clip = kept;
    }
    let mut data = humanoid.new_data();
    let mut scratch = ClipScratch::new(&humanoid);
    let (mut qpos, mut qvel) = (vec![0.0; humanoid.nq()], vec![0.0; humanoid.nv()]);
    let root = humanoid.root_body();
    let dt = 1.0 / 240.0;
    let mut flight: Option<Flight> = None;
    println!(
        "{name}: flights with every body over {height} m, {} kg",
        humanoid.total_mass()
    );
    for i in 0..=(clip.duration() / dt) as usize {
        let t = i as f64 * dt;
        let window = CLIP_VELOCITY_WINDOW;
        write_clip_state(
            &humanoid,
            &clip,
            t,
            window,
            &mut scratch,
            &mut qpos,
            &mut qvel,
        );
        data.qpos_mut().copy_from_slice(&qpos);
        data.qvel_mut().copy_from_slice(&qvel);
        data.fwd_position();
        data.fwd_velocity();
        data.subtree_vel();
        let l = data.subtree_angmom()[root];
        let momentum = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
        let w = &qvel[humanoid.root_qvel()][3..6];
        let turn_rate = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        let vertical_velocity = data.subtree_linvel()[root][2];
        if humanoid.lowest_point(&data) > height {
            let f = flight.get_or_insert(Flight {
                start: t,
                momentum_at_take_off: momentum,
                largest_momentum: momentum,
                smallest_momentum: momentum,
                turned: 0.0,
                turned_with_momentum_kept: 0.0,
                largest_lag: 0.0,
                vertical_velocity_at_take_off: vertical_velocity,
            });
            f.largest_momentum = f.largest_momentum.max(momentum);
            f.smallest_momentum = f.smallest_momentum.min(momentum);
            f.turned += turn_rate * dt;
            f.turned_with_momentum_kept +=
                turn_rate * f.momentum_at_take_off / momentum.max(1e-9) * dt;
            f.largest_lag = f
                .largest_lag
                .max((f.turned - f.turned_with_momentum_kept).abs());
            continue;
        }
        if let Some(f) = flight.take() {
            let seconds = t - dt - f.start;
            if seconds < 0.05 {
                continue;
            }
            println!(
                "{:.3}–{:.3} s: angular momentum {:.1} kg·m²/s at take-off, {:.1}–{:.1} in the \
                 air ({:.2}× its take-off's at most); the root turns {:.0}° in the air, {:.0}° \
                 with the take-off's momentum kept, the two apart by up to {:.0}°; the centre of mass accelerates at {:.1} m/s² \
                 upwards",
                f.start,
                t - dt,
                f.momentum_at_take_off,
                f.smallest_momentum,
                f.largest_momentum,
                f.largest_momentum / f.momentum_at_take_off,
                f.turned.to_degrees(),
                f.turned_with_momentum_kept.to_degrees(),
                f.largest_lag.to_degrees(),
                (vertical_velocity - f.vertical_velocity_at_take_off) / seconds
            );
        }
    }
}
