//! The README's training loop is `examples/train_loop.rs`, which cargo
//! compiles with the tests: the loop a reader copies builds.

#[test]
fn the_readme_loop_is_the_compiled_example() {
    // The crate's folder as cargo gives it at run time (a binary reused from
    // another checkout of a shared target folder reads this one's).
    let root = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").to_string());
    let readme = std::fs::read_to_string(format!("{root}/README.md")).unwrap();
    let example = std::fs::read_to_string(format!("{root}/examples/train_loop.rs")).unwrap();
    let start = readme.find("```rust\n").expect("a rust block") + "```rust\n".len();
    let end = start + readme[start..].find("```\n").expect("its end");
    assert_eq!(&readme[start..end], example);
    assert!(example.lines().count() <= 20, "a loop of at most 20 lines");
}
