//! The proof that a new environment is one implementation: the coin game of
//! `examples/coin_game.rs`, written through the public `Task` and `Trainer`
//! traits only, runs through a sweep (parallel runs, recording, tables,
//! pictures), resumes from disk, and gets its rows in Table 4, with no
//! change to the library.

#[path = "../examples/coin_game.rs"]
mod coin_game;

use coin_game::{coin_figure, coin_sweep};
use dialbits::sweeps::driver::run_sweep;

#[test]
fn a_task_written_outside_the_library_runs_through_sweep_resume_and_table4() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = coin_sweep(dir.path());
    let fig = coin_figure(600);
    let first = run_sweep(&fig, &sweep).unwrap();
    assert_eq!((first.jobs.len(), first.trained), (6, 6));
    let table = first.table_path.clone().expect("a whole sweep writes its table");
    assert!(table.ends_with("data/coin_game.csv"));
    assert!(dir.path().join("figures/coin_game.png").exists());
    assert!(dir.path().join("data/networks/coin_game/ste-seed0.json").exists());
    // The summary is Table 4's computation: STE learns the one-bit code, the
    // cut channel stays at a coin flip.
    let ste = &first.summary[0];
    let no_comm = &first.summary[1];
    assert_eq!((ste.unit.as_str(), no_comm.unit.as_str()), ("ste", "no-comm"));
    assert!(ste.mean > 0.95, "STE: {ste:?}");
    // 200 episodes x 6 final points x 3 seeds: a coin flip's mean has sd 0.012.
    assert!((no_comm.mean - 0.5).abs() < 0.08, "no-comm: {no_comm:?}");

    // Resume: the same sweep finds every run on disk and trains nothing; the table is the same.
    let before = std::fs::read(&table).unwrap();
    let second = run_sweep(&fig, &sweep).unwrap();
    assert_eq!(second.trained, 0);
    assert_eq!(std::fs::read(&table).unwrap(), before);
    assert_eq!(second.summary, first.summary);
    // Another budget on the same folder is refused, naming what differs.
    let e = run_sweep(&coin_figure(700), &sweep).unwrap_err().to_string();
    assert!(e.contains("train.iterations"), "{e}");

    // Table 4 has the toy's rows, without paper cells (it is not in the paper).
    let rows = dialbits::reports::analysis::table4(&[dir.path().join("data")]).unwrap();
    let mine: Vec<_> = rows.iter().filter(|r| r.experiment == "coin_game").collect();
    assert_eq!(mine.len(), 2);
    assert_eq!(mine[0].seeds, 3);
    let md = dialbits::reports::analysis::table4_markdown(&rows);
    assert!(md.contains("| coin_game | ste |"), "{md}");
}
