//! The bits the Python package must reproduce: every unit's training and
//! evaluation forward, the bit-flip channel and the environments' first
//! episodes, from fixed seeds, as computed here in Rust. The file
//! `python/tests/fixtures/same_bits.json` holds them (f32 values as their bit
//! patterns); this test checks that the Rust side still computes that file,
//! and `python/tests/test_units.py` that the wheel computes it too, so the two
//! sides agree bit for bit. `DISCO_WRITE_FIXTURES=1 cargo test -p disco-core
//! --test python_fixture` rewrites it after a deliberate numerics change.

use disco_core::communication::channel::Channel;
use disco_core::communication::units::{UnitKind, UnitParams};
use disco_core::environments::{Integration, MatrixGame, SpeakerListener, SwitchRiddle};
use disco_core::rng::rng_from_seed;
use ndarray::Array2;
use serde_json::{json, Value};

/// The fixture, found from the crate's folder as cargo gives it when the
/// test runs (a test binary reused from another checkout of a shared target
/// folder still reads this one's), else as it was at compile time.
fn fixture() -> String {
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").to_string());
    format!("{dir}/../../python/tests/fixtures/same_bits.json")
}

fn bits(a: &Array2<f32>) -> Value {
    json!(a.iter().map(|v| v.to_bits()).collect::<Vec<u32>>())
}

/// Logits with negatives, zeros, large values and values near the units' thresholds.
fn logits() -> Array2<f32> {
    Array2::from_shape_vec(
        (4, 3),
        vec![-3.0, -0.25, 0.0, 0.1, 0.5, 1.75, 4.0, -6.5, 0.75, 2.5, -1.0, 12.0],
    )
    .unwrap()
}

fn compute() -> Value {
    let x = logits();
    let mut units = serde_json::Map::new();
    for kind in UnitKind::ALL {
        let unit = kind.build(UnitParams::default()).unwrap();
        let (m, cache) = unit.forward_train(x.view(), &mut rng_from_seed(7));
        let eval = unit.forward_eval(x.view(), &mut rng_from_seed(11));
        units.insert(
            kind.name().to_string(),
            json!({"train": bits(&m), "dm_dx": bits(&cache.dm_dx), "eval": bits(&eval)}),
        );
    }
    let sent = Array2::from_shape_fn((3, 6), |(i, j)| ((i * 7 + j * 3) % 2) as f32);
    let (out, cache) = Channel::BitFlip { p: 0.5, k: 1 }.forward(sent.view(), 3, &mut rng_from_seed(5));
    let mut matrix = MatrixGame::new(5, 256).unwrap();
    let numbers = matrix.reset(42).numbers;
    let mut sl = SpeakerListener::new(Integration::V4);
    let (speaker, listener) = sl.reset(42);
    let mut switch = SwitchRiddle::new(4).unwrap();
    switch.reset(42);
    let schedule: Vec<usize> = (0..switch.days()).map(|d| switch.room_on(d)).collect();
    json!({
        "logits": x.iter().copied().collect::<Vec<f32>>(),
        "logits_shape": [4, 3],
        "train_seed": 7,
        "eval_seed": 11,
        "units": units,
        "bit_flip": {"seed": 5, "bits": 3, "p": 0.5, "k": 1, "sent": bits(&sent), "shape": [3, 6],
                     "received": bits(&out), "sign": bits(&cache.dm_out_dm_in)},
        "matrix_5_256_seed_42": numbers,
        "speaker_listener_v4_seed_42": {
            "speaker": speaker.iter().map(|&v| (v as f32).to_bits()).collect::<Vec<u32>>(),
            "listener": listener.iter().map(|&v| (v as f32).to_bits()).collect::<Vec<u32>>(),
        },
        "switch_4_seed_42_schedule": schedule,
    })
}

#[test]
fn the_python_fixture_is_what_the_rust_side_computes() {
    let now = compute();
    let path = fixture();
    if std::env::var_os("DISCO_WRITE_FIXTURES").is_some() {
        std::fs::write(&path, serde_json::to_string_pretty(&now).unwrap() + "\n").unwrap();
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("reading {path}: {e}"));
    let saved: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(saved, now, "the Rust side no longer computes {path}");
    // The fixture says something: the noisy units' training bits differ from the noiseless STE's.
    assert_ne!(saved["units"]["dru"]["train"], saved["units"]["ste"]["train"]);
}
