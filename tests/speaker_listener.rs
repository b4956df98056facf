//! The speaker-listener environment against the reference implementation.

use dialbits::environments::{Integration, SpeakerListener, SpeakerListenerState, EPISODE_STEPS, LANDMARK_COLORS};
use dialbits::rng::rng_from_seed;
use serde_json::Value;

fn fixture(version: &str) -> Value {
    let path = format!(
        "{}/tests/fixtures/speaker_listener_{version}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(&path).expect("fixture exists")).expect("fixture parses")
}

fn pair(v: &Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

/// Replays every fixture episode; returns the largest absolute difference seen.
fn replay(version: &str, integration: Integration) -> f64 {
    let fx = fixture(version);
    let mut worst = 0.0f64;
    let mut compared = 0usize;
    for ep in fx["episodes"].as_array().unwrap() {
        let init = &ep["initial"];
        let lms = init["landmarks"].as_array().unwrap();
        let mut env = SpeakerListener::new(integration);
        env.set_state(SpeakerListenerState {
            speaker_pos: pair(&init["speaker_pos"]),
            listener_pos: pair(&init["listener_pos"]),
            listener_vel: pair(&init["listener_vel"]),
            landmarks: [pair(&lms[0]), pair(&lms[1]), pair(&lms[2])],
            goal: init["goal"].as_u64().unwrap() as usize,
            t: 0,
        })
        .unwrap();
        let steps = ep["steps"].as_array().unwrap();
        assert_eq!(steps.len(), EPISODE_STEPS);
        for (t, s) in steps.iter().enumerate() {
            let out = env.step(s["listener_action"].as_u64().unwrap() as usize).unwrap();
            let lo = s["listener_obs"].as_array().unwrap();
            assert_eq!(lo.len(), 11, "the reference listener sees 8 numbers + a 3-bit message");
            for (i, &v) in out.listener_obs.iter().enumerate() {
                worst = worst.max((v - lo[i].as_f64().unwrap()).abs());
                compared += 1;
            }
            for (i, v) in s["speaker_obs"].as_array().unwrap().iter().enumerate() {
                worst = worst.max((out.speaker_obs[i] - v.as_f64().unwrap()).abs());
                compared += 1;
            }
            for (i, v) in s["rewards"].as_array().unwrap().iter().enumerate() {
                worst = worst.max((f64::from(out.rewards[i] as f32) - v.as_f64().unwrap()).abs());
                compared += 1;
            }
            let p = pair(&s["listener_pos"]);
            worst = worst.max(
                (env.state().listener_pos[0] - p[0])
                    .abs()
                    .max((env.state().listener_pos[1] - p[1]).abs()),
            );
            assert_eq!(out.truncations[0], t + 1 == EPISODE_STEPS);
        }
    }
    assert!(compared > 1000);
    worst
}

#[test]
fn v3_replays_the_reference_to_1e6() {
    let w = replay("v3", Integration::V3);
    assert!(w < 1e-6, "largest difference {w}");
}

#[test]
fn v4_replays_the_reference_to_1e6() {
    let w = replay("v4", Integration::V4);
    assert!(w < 1e-6, "largest difference {w}");
}

#[test]
fn the_two_integration_orders_really_differ() {
    assert!(replay("v3", Integration::V4) > 1e-3);
}

#[test]
fn observations_have_the_spec_layout_and_episodes_truncate_at_25() {
    let mut env = SpeakerListener::new(Integration::V3);
    let (s, l) = env.reset(3);
    let st = *env.state();
    assert_eq!(s, LANDMARK_COLORS[st.goal]);
    assert_eq!(&l[0..2], &[0.0, 0.0], "velocity starts at zero");
    for i in 0..3 {
        assert_eq!(l[2 + 2 * i], st.landmarks[i][0] - st.listener_pos[0]);
        assert_eq!(l[3 + 2 * i], st.landmarks[i][1] - st.listener_pos[1]);
    }
    for pos in [
        st.speaker_pos,
        st.listener_pos,
        st.landmarks[0],
        st.landmarks[1],
        st.landmarks[2],
    ] {
        assert!(pos.iter().all(|v| (-1.0..=1.0).contains(v)));
    }
    for t in 0..EPISODE_STEPS {
        let out = env.step(2).unwrap();
        assert_eq!(out.truncations, [t + 1 == EPISODE_STEPS; 2]);
        assert_eq!(out.terminations, [false; 2]);
        assert_eq!(out.rewards[0], out.rewards[1]);
    }
    assert!(env.step(0).is_err(), "stepping past the end is an error");
    env.reset(4);
    assert!(env.step(5).is_err(), "unknown action");
}

/// The return of a scripted listener over many episodes (2 x the sum of rewards).
fn scripted_return(policy: impl Fn(&SpeakerListenerState) -> usize) -> f64 {
    let mut env = SpeakerListener::new(Integration::V3);
    let mut rng = rng_from_seed(5);
    let episodes = 500;
    let mut total = 0.0;
    for _ in 0..episodes {
        env.reset_with(&mut rng);
        for _ in 0..EPISODE_STEPS {
            let a = policy(env.state());
            total += 2.0 * env.step(a).unwrap().rewards[0];
        }
    }
    total / episodes as f64
}

/// Heads for `target` with a little damping: the axis with the larger error gets the force.
fn head_for(s: &SpeakerListenerState, target: [f64; 2]) -> usize {
    let e = [
        target[0] - s.listener_pos[0] - 0.3 * s.listener_vel[0],
        target[1] - s.listener_pos[1] - 0.3 * s.listener_vel[1],
    ];
    if e[0].abs().max(e[1].abs()) < 0.02 {
        0
    } else if e[0].abs() > e[1].abs() {
        if e[0] > 0.0 {
            2
        } else {
            1
        }
    } else if e[1] > 0.0 {
        4
    } else {
        3
    }
}

/// Scale of the reference environment (PettingZoo's MPE): greedy about -12, centroid about -29,
/// standing still about -67.
#[test]
fn heading_for_the_goal_beats_parking_at_the_centroid() {
    let greedy = scripted_return(|s| head_for(s, s.landmarks[s.goal]));
    let centroid = scripted_return(|s| {
        let c = [
            (s.landmarks[0][0] + s.landmarks[1][0] + s.landmarks[2][0]) / 3.0,
            (s.landmarks[0][1] + s.landmarks[1][1] + s.landmarks[2][1]) / 3.0,
        ];
        head_for(s, c)
    });
    let still = scripted_return(|_| 0);
    eprintln!("scripted listeners: greedy {greedy:.2}, centroid {centroid:.2}, still {still:.2}");
    assert!(greedy > -18.0, "greedy {greedy}");
    assert!(greedy > centroid + 8.0, "greedy {greedy} vs centroid {centroid}");
    assert!(centroid < -22.0 && centroid > -40.0, "centroid {centroid}");
    assert!(still < centroid - 20.0, "still {still}");
}
