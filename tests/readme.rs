//! The result numbers of the README and of the book (`docs/src`) are quoted
//! from generated files, never typed: every `<!-- include: PATH [table N |
//! block N] -->` block is checked against its file (`scripts/sync_readme.py`
//! writes them).

use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The Markdown tables of a text (runs of lines starting with `|`).
fn tables(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur: Vec<&str> = Vec::new();
    for line in text.lines() {
        if line.starts_with('|') {
            cur.push(line);
        } else if !cur.is_empty() {
            out.push(cur.join("\n"));
            cur.clear();
        }
    }
    if !cur.is_empty() {
        out.push(cur.join("\n"));
    }
    out
}

/// The blocks of a text (between blank lines).
fn blocks(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur: Vec<&str> = Vec::new();
    for line in text.lines() {
        if line.trim().is_empty() {
            if !cur.is_empty() {
                out.push(cur.join("\n"));
                cur.clear();
            }
        } else {
            cur.push(line);
        }
    }
    if !cur.is_empty() {
        out.push(cur.join("\n"));
    }
    out
}

/// The README and every page of the book.
fn pages() -> Vec<std::path::PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push(p);
            }
        }
    }
    let mut out = vec![root().join("README.md")];
    walk(&root().join("docs/src"), &mut out);
    out
}

/// Every included block of the README and the book: (page: marker, the
/// block, what its file gives).
fn includes() -> Vec<(String, String, String)> {
    let mut out = Vec::new();
    for page in pages() {
        out.extend(includes_of(&page));
    }
    out
}

/// The included blocks of one page.
fn includes_of(page: &Path) -> Vec<(String, String, String)> {
    let readme = std::fs::read_to_string(page).unwrap();
    let lines: Vec<&str> = readme.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i].trim();
        if let Some(spec) = line.strip_prefix("<!-- include: ").and_then(|l| l.strip_suffix(" -->")) {
            let end = (i + 1..lines.len())
                .find(|&j| lines[j].trim() == "<!-- end include -->")
                .unwrap_or_else(|| panic!("`{line}` has no end marker"));
            let block = lines[i + 1..end].join("\n");
            let words: Vec<&str> = spec.split_whitespace().collect();
            let text = std::fs::read_to_string(root().join(words[0])).unwrap_or_else(|e| panic!("{}: {e}", words[0]));
            let want = match words.as_slice() {
                [_] => text.trim_end().to_string(),
                [_, kind, n] => {
                    let n: usize = n.parse().unwrap();
                    let parts = if *kind == "table" { tables(&text) } else { blocks(&text) };
                    parts
                        .get(n - 1)
                        .unwrap_or_else(|| panic!("{} has no {kind} {n}", words[0]))
                        .trim_end()
                        .to_string()
                }
                _ => panic!("bad include `{spec}`"),
            };
            out.push((spec.to_string(), block, want));
            i = end;
        }
        i += 1;
    }
    out
}

#[test]
fn every_quoted_result_is_its_generated_file() {
    let found = includes();
    for (spec, block, want) in &found {
        assert_eq!(
            block.trim_end(),
            want,
            "the quoted block `{spec}` differs from its file: run scripts/sync_readme.py"
        );
        // A block number that slid onto a heading or a lead-in line (a new
        // section earlier in the file) quotes nothing of substance.
        let lines: Vec<&str> = want.lines().filter(|l| !l.trim().is_empty()).collect();
        let bare = lines.len() == 1 && (lines[0].starts_with('#') || lines[0].trim_end().ends_with(':'));
        assert!(
            !bare,
            "the quoted block `{spec}` is only `{}`: its number slid",
            lines[0]
        );
    }
    let specs: Vec<&str> = found.iter().map(|f| f.0.as_str()).collect();
    for needed in [
        "analysis/table4.md table 1",
        "analysis/findings.md",
        "analysis/seeds20/findings.md",
        "analysis/claims.md table 1",
        "analysis/claims_by_setting.md table 1",
    ] {
        assert!(specs.contains(&needed), "the README or the book quotes {needed}");
    }
    // The README quotes Table 4 at a glance (its last table: one row per
    // unit, every experiment a column), the map and the choices.
    let quoted = includes_of(&root().join("README.md"));
    assert!(
        quoted
            .iter()
            .any(|(spec, block, _)| spec.starts_with("analysis/table4.md table ")
                && block.starts_with("| unit | simple_matrix (")),
        "the README quotes Table 4 at a glance"
    );
    let readme: Vec<String> = quoted.into_iter().map(|f| f.0).collect();
    // What it found: the map's and the divergence study's answers.
    for needed in [
        "analysis/claims_by_setting.md block 4",
        "analysis/divergences.md block 4",
    ] {
        assert!(readme.iter().any(|s| s == needed), "the README quotes {needed}");
    }
    // The full map and the choices are the book's.
    let book = includes_of(&root().join("docs/src/claims.md"));
    assert!(book.iter().any(|f| f.0 == "analysis/claims_by_setting.md table 1"));
    // Every claim and the later finding are judged in the quoted claims table.
    let claims = &found.iter().find(|f| f.0 == "analysis/claims.md table 1").unwrap().1;
    for id in [
        "| 1 |", "| 2 |", "| 3 |", "| 4 |", "| 5 |", "| 6 |", "| 7 |", "| 8 |", "| 2023 |",
    ] {
        assert!(claims.contains(id), "{id}");
    }
}

/// The prose of a text outside its quoted blocks.
fn prose_of(text: &str) -> String {
    let mut prose = String::new();
    let mut inside = false;
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with("<!-- include: ") {
            inside = true;
        } else if t == "<!-- end include -->" {
            inside = false;
        } else if !inside {
            prose.push_str(line);
            prose.push('\n');
        }
    }
    prose
}

/// Outside the quoted blocks, the README's results and the book's results
/// and claims pages state no verdict of their own.
#[test]
fn the_results_prose_states_no_verdict_outside_the_quotes() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let start = readme.find("## What it found").unwrap();
    let end = readme[start + 3..]
        .find("\n## ")
        .map_or(readme.len(), |e| start + 3 + e);
    let mut texts = vec![("README.md".to_string(), prose_of(&readme[start..end]))];
    for page in ["results.md", "claims.md", "beyond.md"] {
        let text = std::fs::read_to_string(root().join("docs/src").join(page)).unwrap();
        texts.push((page.to_string(), prose_of(&text)));
    }
    for (page, prose) in texts {
        for verdict in ["holds (", "does not hold (", "inconclusive (", "partly ("] {
            assert!(!prose.contains(verdict), "{page}: a verdict in the prose: `{verdict}`");
        }
        // Nor a verdict in words: "claim 3 does not hold", "Claim 6 holds".
        let words: Vec<&str> = prose.split_whitespace().collect();
        for w in words.windows(3) {
            let claim = w[0].eq_ignore_ascii_case("claim") && w[1].trim_end_matches([',', ':']).parse::<u32>().is_ok();
            let verdict = ["holds", "does", "partly", "is"].contains(&w[2]);
            assert!(!(claim && verdict), "{page}: a verdict in the prose: `{}`", w.join(" "));
        }
    }
}

/// The book's speed summary is `analysis/speed.md` (the benchmark's own
/// output) summarised: per experiment and regime, the range over the units of
/// the median-block iterations per second and of the products' GFLOP/s.
#[test]
fn the_speed_summary_is_the_benchmarks_table() {
    let root = root();
    let readme = std::fs::read_to_string(root.join("docs/src/speed.md")).unwrap();
    let speed = std::fs::read_to_string(root.join("analysis/speed.md")).unwrap();
    let begin = readme
        .find("<!-- speed:")
        .expect("the speed page marks its speed summary");
    let end = readme.find("<!-- end of speed -->").expect("and its end");
    let block = &readme[begin..end];
    let table = block[block.find('\n').unwrap() + 1..].trim_end();
    let lead = |cell: &str| -> Option<f64> { cell.split_whitespace().next().and_then(|v| v.parse().ok()) };
    let mut groups: Vec<(String, String, Vec<f64>, Vec<f64>)> = Vec::new();
    let rows = speed
        .lines()
        .skip_while(|l| !l.starts_with("| experiment | regime | unit |"))
        .skip(2);
    for line in rows.filter(|l| l.starts_with('|')) {
        let cells: Vec<&str> = line.trim_matches('|').split(" | ").map(str::trim).collect();
        let key = (cells[0].to_string(), cells[1].to_string());
        let at = match groups
            .iter()
            .position(|g| (g.0.as_str(), g.1.as_str()) == (key.0.as_str(), key.1.as_str()))
        {
            Some(i) => i,
            None => {
                groups.push((key.0, key.1, Vec::new(), Vec::new()));
                groups.len() - 1
            }
        };
        groups[at].2.extend(lead(cells[3]));
        groups[at].3.extend(lead(cells[5]));
    }
    assert!(
        groups.len() >= 10,
        "the benchmark's table has every experiment and regime"
    );
    let range = |v: &[f64], digits: usize| -> String {
        if v.is_empty() {
            return String::new();
        }
        let (lo, hi) = v.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        format!("{lo:.digits$}-{hi:.digits$}")
    };
    let mut want = String::from(
        "| experiment | regime | iterations/s (units' range) | GFLOP/s in products |\n|---|---|---|---|\n",
    );
    for (e, r, its, gf) in &groups {
        want.push_str(&format!("| {e} | {r} | {} | {} |\n", range(its, 0), range(gf, 1)));
    }
    assert_eq!(table, want.trim_end());
}

/// The README is a page: at most 120 lines and 10,000 characters, no table
/// cell over 200; the five units named in full; the prerequisites and the
/// `--quick` run in its first 40 lines; the finding quoted from generated
/// files, before the prerequisites; and every section in the order a
/// newcomer reads.
#[test]
fn the_readme_is_one_page_in_a_newcomers_order() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let lines: Vec<&str> = readme.lines().collect();
    assert!(lines.len() <= 120, "README.md has {} lines", lines.len());
    assert!(
        readme.chars().count() <= 10_000,
        "README.md has {} characters",
        readme.chars().count()
    );
    for (n, line) in lines.iter().enumerate().filter(|(_, l)| l.starts_with('|')) {
        for cell in line.trim_matches('|').split(" | ") {
            assert!(
                cell.chars().count() <= 200,
                "README.md:{}: a cell of {} characters",
                n + 1,
                cell.chars().count()
            );
        }
    }
    let head = lines[..40.min(lines.len())].join("\n");
    for unit in [
        "discretise/regularise unit",
        "straight-through estimator",
        "Gumbel-Softmax",
        "straight-through DRU",
        "straight-through Gumbel-Softmax",
    ] {
        assert!(head.contains(unit), "the first 40 lines name `{unit}`");
    }
    assert!(
        head.contains("## Prerequisites"),
        "the prerequisites are in the first 40 lines"
    );
    assert!(
        head.contains("reproduce -- --quick"),
        "the --quick run is in the first 40 lines"
    );
    let order = [
        "## What it found",
        "## Prerequisites",
        "## One minute",
        "## The whole paper",
        "## The tests",
        "## The viewer",
        "## From Python",
        "## The book",
    ];
    let at: Vec<usize> = order
        .iter()
        .map(|h| readme.find(h).unwrap_or_else(|| panic!("README.md has `{h}`")))
        .collect();
    assert!(
        at.windows(2).all(|w| w[0] < w[1]),
        "README.md's sections are in the order {order:?}"
    );
    // The finding is quoted, not written by hand.
    let found = &readme[at[0]..at[1]];
    assert!(
        found.contains("<!-- include: analysis/"),
        "the finding is quoted from a generated file"
    );
    // The viewer's screenshot is in the book's folder, so the book shows it too.
    let shot = readme
        .lines()
        .find_map(|l| {
            l.strip_prefix("![")
                .and_then(|r| r.split_once("]("))
                .map(|(_, p)| p.trim_end_matches(')'))
        })
        .expect("the README shows a screenshot");
    assert!(
        shot.starts_with("docs/src/images/") && root().join(shot).exists(),
        "{shot}"
    );
}

/// The run-set schema page lists every column the code writes, in each
/// file's table, and no column it does not write.
#[test]
fn the_schema_page_is_the_sets_columns() {
    let page = std::fs::read_to_string(root().join("docs/src/schema.md")).unwrap();
    let section = |title: &str| -> Vec<String> {
        let at = page.find(title).unwrap_or_else(|| panic!("schema.md has `{title}`"));
        page[at..]
            .lines()
            .skip_while(|l| !l.starts_with("| column |"))
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .map(|l| l.trim_start_matches("| `").split('`').next().unwrap().to_string())
            .collect()
    };
    let points = section("## `<name>.points.csv.xz`");
    let runs = section("## `<name>.runs.csv.xz`");
    assert_eq!(
        points,
        dialbits::reports::published::points_columns(),
        "the points file's columns"
    );
    assert_eq!(
        runs,
        dialbits::reports::published::runs_columns(),
        "the runs file's columns"
    );
}

/// The pages of measurements: a measured number may sit in prose there, in
/// a paragraph that says when it was measured (`measured on` / `before`
/// with a date) and with which command (a code span), or later in the same
/// section as such a paragraph (a section led by its measurement line).
const MEASUREMENT_PAGES: [&str; 4] = ["measurements.md", "speed.md", "reliability.md", "python.md"];

/// The numbers prose may state without a quote or a measurement line: the
/// protocol's constants, each named.
const ALLOWED: [(&str, &str); 8] = [
    (
        "5 seeds",
        "the paper's five seeds per cell (claims::controls::PAPER_SEEDS)",
    ),
    (
        "20 seeds",
        "the map's and Table 4's larger seed count (claims_by_setting --seeds)",
    ),
    (
        "10 seeds",
        "the arms' first stage and the rllib column (experiments::arms)",
    ),
    ("3 seeds", "the committed searches' seeds (analysis/search/*.json runs)"),
    ("95%", "the claims' decision share (claims::DECIDED)"),
    ("5%", "its complement"),
    ("10%", "Table 4's final 10% of training"),
    ("100%", "a whole"),
];

/// Words after a number that make it a measurement (a time, a size, a
/// count of runs or seeds, a ratio in words).
const UNITS: [&str; 20] = [
    "ms",
    "us",
    "µs",
    "s",
    "min",
    "minute",
    "minutes",
    "second",
    "seconds",
    "h",
    "hour",
    "hours",
    "it/s",
    "GFLOP/s",
    "MB",
    "GB",
    "runs",
    "seeds",
    "core-minutes",
    "times",
];

/// A number, a range of numbers (`13-17`, `0.1-0.3`) or one with a `%` or
/// ratio `x` suffix; the suffix if any.
fn number_word(w: &str) -> Option<&str> {
    let body = w.trim_end_matches(['%', 'x']);
    let suffix = &w[body.len()..];
    let ok = !body.is_empty()
        && body.starts_with(|c: char| c.is_ascii_digit())
        && body.ends_with(|c: char| c.is_ascii_digit())
        && body.chars().all(|c| c.is_ascii_digit() || ".,-–".contains(c));
    (ok && suffix.len() <= 1).then_some(suffix)
}

/// The measured numbers of one page's prose outside quoted blocks, code and
/// measurement paragraphs: (line, the words).
fn measured_numbers(page: &str, text: &str) -> Vec<(usize, String)> {
    let measurements = MEASUREMENT_PAGES.contains(&page);
    let dated = |p: &str| {
        let lower = p.to_lowercase();
        let at = ["measured on", "measured before", "measured by"]
            .iter()
            .filter_map(|k| lower.find(k))
            .min();
        at.is_some_and(|i| {
            lower.as_bytes()[i..]
                .windows(10)
                .any(|w| w.starts_with(b"20") && w[4] == b'-' && w[7] == b'-')
        }) && p.contains('`')
    };
    let mut hits = Vec::new();
    let (mut inside, mut code, mut section_dated) = (false, false, false);
    let lines: Vec<&str> = text.lines().collect();
    let mut i = 0;
    while i < lines.len() {
        // One paragraph: lines up to a blank one.
        let start = i;
        while i < lines.len() && !lines[i].trim().is_empty() {
            i += 1;
        }
        let para = lines[start..i].join("\n");
        if lines.get(start).is_some_and(|l| l.starts_with('#')) {
            section_dated = false;
        }
        section_dated |= dated(&para);
        let exempt = measurements && section_dated;
        for (k, line) in lines[start..i].iter().enumerate() {
            let t = line.trim();
            if t.starts_with("```") {
                code = !code;
                continue;
            }
            if t.starts_with("<!-- include:") {
                inside = true;
                continue;
            }
            if t == "<!-- end include -->" {
                inside = false;
                continue;
            }
            if code || inside || exempt {
                continue;
            }
            // Code spans and link targets are commands and paths, not prose.
            let mut prose = String::new();
            let mut in_code = false;
            for c in line.chars() {
                if c == '`' {
                    in_code = !in_code;
                } else if !in_code {
                    prose.push(c);
                }
            }
            let words: Vec<String> = prose
                .split_whitespace()
                .map(|w| {
                    w.trim_matches(|c: char| "()[],;:*_\"'".contains(c))
                        .trim_end_matches('.')
                        .to_string()
                })
                .collect();
            for (j, w) in words.iter().enumerate() {
                let Some(suffix) = number_word(w) else { continue };
                let next = words.get(j + 1).map_or("", |s| s.as_str());
                let said = if suffix.is_empty() {
                    if !UNITS.contains(&next) {
                        continue;
                    }
                    format!("{w} {next}")
                } else {
                    w.clone()
                };
                if !ALLOWED.iter().any(|a| a.0 == said) {
                    hits.push((start + k + 1, said));
                }
            }
        }
        i += 1;
    }
    hits
}

/// Every measured number in the README's and the book's prose is quoted
/// from a generated file or sits on a dated, command-bearing measurement
/// line of a page of measurements (`docs/src/measurements.md`), so none
/// can go stale unseen.
#[test]
fn no_measured_number_in_prose_is_left_unquoted() {
    let mut all = Vec::new();
    for p in pages() {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        let text = std::fs::read_to_string(&p).unwrap();
        for (line, said) in measured_numbers(&name, &text) {
            all.push(format!(
                "{}:{line}: `{said}`",
                p.strip_prefix(root()).unwrap().display()
            ));
        }
    }
    assert!(
        all.is_empty(),
        "measured numbers in prose, neither quoted nor on a measurement line:\n{}",
        all.join("\n")
    );
}

/// The scan finds a planted stale number, and lets the same number stand
/// in a quote, in code, and on a dated measurement line of a measurements page.
#[test]
fn the_prose_number_scan_catches_a_planted_number() {
    let planted = "The whole paper takes 20 min 25 s (180 runs), 13-17x the peer.\n";
    let hits: Vec<String> = measured_numbers("quick-start.md", planted)
        .into_iter()
        .map(|h| h.1)
        .collect();
    assert_eq!(hits, ["20 min", "25 s", "180 runs", "13-17x"]);
    let quoted = "<!-- include: analysis/speed.md table 1 -->\n| 1.45x | 20 min |\n<!-- end include -->\n";
    assert!(measured_numbers("README.md", quoted).is_empty());
    assert!(measured_numbers("README.md", "Run `reproduce --seeds 180` in 5 seeds.\n").is_empty());
    let line = "Measured on 2026-12-25 with `cargo run --bin reproduce`: 12 min 15 s.\n";
    assert!(measured_numbers("measurements.md", line).is_empty());
    // The same line on a page that is not one of measurements, or undated, is caught.
    assert_eq!(measured_numbers("quick-start.md", line).len(), 2);
    assert_eq!(
        measured_numbers("measurements.md", "It took 12 min with `reproduce`.\n").len(),
        1
    );
    // A section led by a measurement line covers its later paragraphs, and
    // the next heading ends it.
    let section = format!("## A\n\n{line}\nThen 3 min.\n\n## B\n\nThen 4 min.\n");
    let hits: Vec<String> = measured_numbers("speed.md", &section)
        .into_iter()
        .map(|h| h.1)
        .collect();
    assert_eq!(hits, ["4 min"]);
}

/// The commands of the README and the book (`cargo run --bin NAME -- ...`
/// lines of their code blocks, and such code spans in their prose).
fn book_commands() -> Vec<(String, usize, String, Vec<String>)> {
    let mut out = Vec::new();
    for p in pages() {
        let text = std::fs::read_to_string(&p).unwrap();
        let name = p.strip_prefix(root()).unwrap().display().to_string();
        let mut code = false;
        for (i, line) in text.lines().enumerate() {
            if line.trim_start().starts_with("```") {
                code = !code;
                continue;
            }
            let candidates: Vec<String> = if code {
                vec![line.to_string()]
            } else {
                line.split('`').skip(1).step_by(2).map(str::to_string).collect()
            };
            for c in candidates {
                let c = c.split('#').next().unwrap_or("").trim().to_string();
                let words: Vec<&str> = c.split_whitespace().collect();
                let Some(at) = words.windows(2).position(|w| w[0] == "--bin") else {
                    continue;
                };
                if !words.starts_with(&["cargo", "run"]) {
                    continue;
                }
                let bin = words[at + 1].to_string();
                // A placeholder (`--bin ...`, `--bin <name>`) names no binary.
                if !bin.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                    continue;
                }
                let flags: Vec<String> = words[at + 2..]
                    .iter()
                    .filter(|w| w.starts_with("--") && **w != "--")
                    .map(|w| w.split('=').next().unwrap().to_string())
                    .collect();
                out.push((name.clone(), i + 1, bin, flags));
            }
        }
    }
    out
}

/// Every command of the book names a binary of the suite and only flags its
/// `--help` lists; one that reads `analysis/data/` (ignored by git, so empty
/// on a fresh clone) comes after a command that trains in the same block.
#[test]
fn the_books_commands_are_the_binaries_flags() {
    let dir = std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf();
    let mut helps: std::collections::BTreeMap<String, String> = Default::default();
    let commands = book_commands();
    assert!(
        commands.len() > 20,
        "the book's commands are found ({})",
        commands.len()
    );
    for (page, line, bin, flags) in &commands {
        let help = helps.entry(bin.clone()).or_insert_with(|| {
            let exe = dir.join(bin);
            assert!(exe.exists(), "{page}:{line}: no binary `{bin}` ({})", exe.display());
            let o = std::process::Command::new(&exe).arg("--help").output().unwrap();
            assert!(o.status.success(), "{bin} --help");
            String::from_utf8_lossy(&o.stdout).to_string()
        });
        for f in flags {
            let listed = help
                .split(|c: char| c.is_whitespace() || c == ',' || c == '[' || c == ']' || c == '=')
                .any(|w| w == f);
            assert!(listed, "{page}:{line}: `{bin}` has no flag `{f}` in its --help");
        }
    }
    // Reading saved networks needs a training first, in the same block.
    for p in pages() {
        let text = std::fs::read_to_string(&p).unwrap();
        let (mut code, mut trained) = (false, false);
        for (i, line) in text.lines().enumerate() {
            if line.trim_start().starts_with("```") {
                code = !code;
                trained = false;
                continue;
            }
            if !code {
                continue;
            }
            if line.contains("analysis/data/") && line.contains("--bin evaluate") {
                assert!(
                    trained,
                    "{}:{}: `evaluate` on a fresh clone's empty analysis/data/ with no training before it",
                    p.display(),
                    i + 1
                );
            }
            trained |= line.contains("--bin fig") || line.contains("--bin reproduce");
        }
    }
}
