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
