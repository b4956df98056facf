//! A sixth discretization unit, added the way the book's "adding a unit" page
//! says: one [`Discretizer`] implementation and one row of `UNITS` (with its
//! `UnitKind` variant), nothing else.
//!
//! The test copies this crate to a scratch workspace, makes exactly those
//! three insertions in `src/communication/units.rs` (no other file changes),
//! and runs the copy's own unit tests (every unit's finite-difference check,
//! the table's consistency, the names' round trips, ...) and a test of its
//! own: the new unit is in `UnitKind::ALL` under its name, neither a paper
//! unit nor a baseline, has its law for the exact gradient, trains on the
//! Matrix game through `train_run`, sends hard bits in evaluation and gets
//! its gradient diagnostics. If a new unit needed one more `match` arm
//! anywhere in the core, the copy would not compile and this test would fail.
//!
//! (The suite matches on no unit either: `tests/architecture.rs` checks that
//! every `match` arm naming a unit sits beside a wildcard.)
//!
//! The copy builds in its own target folder beside this one (the core's
//! dependencies compile once there, later runs only the core: about a minute).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The variant, after the last one.
const VARIANT: &str = "    /// A sixth unit (tests/sixth_unit.rs): H(x) forward, sigmoid'(x) backward.
    SigmoidSte,
";

/// Its row, after the last one.
const ROW: &str = "    UnitFacts {
        kind: UnitKind::SigmoidSte,
        name: \"sigmoid-ste\",
        label: \"sigmoid-STE\",
        color: [188, 189, 34],
        color_name: \"olive\",
        baseline: false,
        cuts_channel: false,
        reads: &[],
        build: |_| Box::new(SigmoidSte),
    },
";

/// Its arithmetic: the straight-through estimator with the sigmoid's slope
/// backward (the \"saturated\" STE), no noise.
const IMPLEMENTATION: &str = "
/// The sigmoid-STE: H(x) forward, the sigmoid's derivative backward.
#[derive(Debug, Clone, Copy)]
pub struct SigmoidSte;

impl Discretizer for SigmoidSte {
    fn draw_noise(&self, _rng: &mut Rng) -> f32 {
        0.0
    }
    fn train(&self, x: f32, _noise: f32) -> (f32, f32) {
        let s = sigmoid(x);
        (heaviside(x), s * (1.0 - s))
    }
    fn soft(&self, x: f32, _noise: f32) -> f32 {
        sigmoid(x)
    }
    fn eval(&self, x: f32, _rng: &mut Rng) -> f32 {
        heaviside(x)
    }
    fn hard_law(&self, params: UnitParams) -> Option<BitLaw> {
        Some(BitLaw::Probit {
            sigma: f64::from(params.sigma),
        })
    }
}
";

/// The copy's own test of the new unit, through the public API only.
const NEW_UNIT_TEST: &str = r#"
use disco_core::communication::{channel::Channel, diagnostics::BitLaw, units::{UnitKind, UnitParams}};
use disco_core::learning::{config::TrainConfig, dial::MatrixSetup, task::train_run};
use disco_core::rng::rng_from_seed;

#[test]
fn the_sixth_unit_is_everywhere_the_table_is() {
    let u: UnitKind = "sigmoid-ste".parse().unwrap();
    assert_eq!(*UnitKind::ALL.last().unwrap(), u);
    assert_eq!(u.name(), "sigmoid-ste");
    assert_eq!(serde_json::to_string(&u).unwrap(), "\"sigmoid-ste\"");
    assert_eq!(u.facts().label, "sigmoid-STE");
    assert!(!u.is_baseline() && !UnitKind::PAPER.contains(&u) && !UnitKind::BASELINES.contains(&u));
    assert_eq!(u.channel(Channel::Identity), Channel::Identity);
    let p = UnitParams::default();
    assert_eq!(BitLaw::of(u, p), Some(BitLaw::Probit { sigma: f64::from(p.sigma) }));

    let game = MatrixSetup { agents: 3, numbers: 4, bits: 2, channel: Channel::Identity };
    let mut cfg = TrainConfig::default();
    (cfg.iterations, cfg.eval_every) = (400, 200);
    let run = train_run(&game, &cfg.checked().unwrap(), u, 0, 5e-5, |_, _| Ok(())).unwrap();
    assert_eq!(run.points.len(), 2);
    assert!(run.points.iter().all(|p| p.eval_return.is_finite()));
    let eval = run.trainer.evaluate(50, &mut rng_from_seed(1)).unwrap();
    assert!(eval.messages.iter().all(|&b| b <= 1) && !eval.messages.is_empty());
    let d = run.trainer.gradient_diagnostics(&mut rng_from_seed(2)).unwrap().expect("a unit with a law has diagnostics");
    assert!(d.cosine.is_finite() && d.variance >= 0.0, "{d:?}");
}
"#;

/// Inserts `what` right before the first `end` after the first `start`.
fn insert_before(text: &str, start: &str, end: &str, what: &str) -> String {
    let from = text.find(start).unwrap_or_else(|| panic!("no `{start}` in units.rs"));
    let at = from
        + text[from..]
            .find(end)
            .unwrap_or_else(|| panic!("no `{end}` after `{start}`"));
    format!("{}{what}{}", &text[..at], &text[at..])
}

/// Copies a folder, recursively.
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// The section of a TOML file that starts at `header`, up to the next header.
fn section(toml: &str, header: &str) -> String {
    let from = toml.find(header).unwrap_or_else(|| panic!("no {header} in Cargo.toml"));
    let rest = &toml[from + header.len()..];
    let end = rest.find("\n[").map_or(rest.len(), |i| i + 1);
    format!("{header}{}", &rest[..end])
}

/// This test binary's target folder (`<target>/debug/deps/sixth_unit-<hash>`).
fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.ancestors().nth(3).unwrap().to_path_buf()
}

#[test]
fn a_sixth_unit_is_one_trait_implementation_and_one_table_row() {
    // The crate's folder at run time (see `readme.rs`), else at compile time.
    let core_dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").to_string());
    let core = Path::new(&core_dir);
    let root = core.parent().unwrap().parent().unwrap();
    let scratch = target_dir().join("sixth-unit");
    let ws = scratch.join("workspace");
    if ws.exists() {
        std::fs::remove_dir_all(&ws).unwrap();
    }
    let copy = ws.join("disco-core");
    copy_dir(&core.join("src"), &copy.join("src"));
    for file in ["Cargo.toml", "README.md"] {
        std::fs::copy(core.join(file), copy.join(file)).unwrap();
    }
    let workspace_toml = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    std::fs::write(
        ws.join("Cargo.toml"),
        format!(
            "[workspace]\nmembers = [\"disco-core\"]\nresolver = \"2\"\n\n{}\n{}",
            section(&workspace_toml, "[workspace.dependencies]"),
            section(&workspace_toml, "[profile.dev]"),
        ),
    )
    .unwrap();
    std::fs::copy(root.join("Cargo.lock"), ws.join("Cargo.lock")).unwrap();

    let units_rs = copy.join("src/communication/units.rs");
    let original = std::fs::read_to_string(&units_rs).unwrap();
    let mut units = insert_before(&original, "pub enum UnitKind {", "}\n", VARIANT);
    units = insert_before(&units, "pub const UNITS: &[UnitFacts] = &[", "];\n", ROW);
    units.push_str(IMPLEMENTATION);
    assert_eq!(
        units.len(),
        original.len() + VARIANT.len() + ROW.len() + IMPLEMENTATION.len()
    );
    std::fs::write(&units_rs, units).unwrap();
    std::fs::create_dir_all(copy.join("tests")).unwrap();
    std::fs::write(copy.join("tests/new_unit.rs"), NEW_UNIT_TEST).unwrap();

    let out = Command::new(env!("CARGO"))
        .current_dir(&ws)
        .env("CARGO_TARGET_DIR", scratch.join("target"))
        // The copy builds as a user's `cargo test` would, whatever wrapper
        // the outer build ran under (CI's clippy pass lints our crates, not it).
        .env_remove("RUSTC_WORKSPACE_WRAPPER")
        .env_remove("CLIPPY_ARGS")
        .args(["test", "--offline", "--lib", "--test", "new_unit", "-q"])
        .output()
        .expect("cargo runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "the copy with a sixth unit failed:\n{stdout}\n{stderr}"
    );
    // Both test targets ran and passed (the library's and the new unit's).
    let passed = stdout.matches("test result: ok.").count();
    assert_eq!(passed, 2, "{stdout}");
}
