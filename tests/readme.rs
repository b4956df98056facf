//! The README's claims table is `analysis/claims.md`'s table, not hand-typed.

#[test]
fn the_readme_claims_table_is_the_claims_file() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let claims = std::fs::read_to_string(root.join("analysis/claims.md")).unwrap();
    let begin = readme.find("<!-- claims:").expect("the README marks its claims table");
    let end = readme.find("<!-- end of claims -->").expect("and its end");
    let block = &readme[begin..end];
    let table = &block[block.find('\n').unwrap() + 1..];
    let file_table = &claims[claims.find("| # | claim |").expect("claims.md has its table")..];
    assert_eq!(table.trim_end(), file_table.trim_end());
    // Every claim and the later finding are judged.
    for id in [
        "| 1 |", "| 2 |", "| 3 |", "| 4 |", "| 5 |", "| 6 |", "| 7 |", "| 8 |", "| 2023 |",
    ] {
        assert!(file_table.contains(id), "{id}");
    }
}

/// The README's speed summary is `analysis/speed.md` (the benchmark's own
/// output) summarised: per experiment and regime, the range over the units of
/// the median-block iterations per second and of the products' GFLOP/s.
#[test]
fn the_readme_speed_summary_is_the_benchmarks_table() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let speed = std::fs::read_to_string(root.join("analysis/speed.md")).unwrap();
    let begin = readme.find("<!-- speed:").expect("the README marks its speed summary");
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
