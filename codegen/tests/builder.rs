//! The build-script `Builder`: it validates every spec before it writes
//! anything, and refuses two specs with the same `name` (they would write
//! the same `<name>.rs`).

use std::path::{Path, PathBuf};

use fastmpc_codegen::Builder;

fn axis_text() -> String {
    let path = format!(
        "{}/../generated/models/ardrone_axis.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read_to_string(path).expect("the shipped axis spec")
}

/// A fresh folder of this test run and an empty output folder in it.
fn scratch(tag: &str) -> (PathBuf, PathBuf) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("builder-{tag}"));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).expect("create a scratch folder");
    (dir, out)
}

fn write(dir: &Path, file: &str, text: &str) -> PathBuf {
    let path = dir.join(file);
    std::fs::write(&path, text).expect("write a spec");
    path
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("the output folder")
        .map(|e| {
            e.expect("an entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    names.sort();
    names
}

/// The shipped axis spec and a copy with `name` and `horizon` replaced, both
/// given to one Builder writing into a fresh folder: (the folder, the two
/// spec paths, the Builder's result).
fn generate_two(tag: &str, name: &str, horizon: &str) -> Two {
    let (dir, out) = scratch(tag);
    let axis = axis_text();
    let first = write(&dir, "first.toml", &axis);
    let edited = axis
        .replace("name = \"ardrone_axis\"", &format!("name = \"{name}\""))
        .replace("horizon = 20", &format!("horizon = {horizon}"));
    let second = write(&dir, "second.toml", &edited);
    let result = Builder::new()
        .spec(&first)
        .spec(&second)
        .out_dir(&out)
        .generate();
    Two {
        out,
        first,
        second,
        line_of_name: 1 + axis
            .lines()
            .position(|l| l.starts_with("name = "))
            .expect("a name line"),
        result,
    }
}

struct Two {
    out: PathBuf,
    first: PathBuf,
    second: PathBuf,
    line_of_name: usize,
    result: Result<Vec<PathBuf>, fastmpc_codegen::Error>,
}

#[test]
fn two_specs_with_one_name_are_refused_before_anything_is_written() {
    // Another horizon, the same name: both would be `ardrone_axis.rs`.
    let two = generate_two("same-name", "ardrone_axis", "10");
    let e = two.result.expect_err("two specs named ardrone_axis");
    let shown = e.to_string();
    let at = format!(
        "{}:{}:8: field `name`: ",
        two.second.display(),
        two.line_of_name
    );
    assert!(
        matches!(e, fastmpc_codegen::Error::Spec(_))
            && shown.starts_with(&at)
            && shown.contains(&two.first.display().to_string()),
        "{shown}"
    );
    assert_eq!(files_in(&two.out), Vec::<String>::new(), "{shown}");
}

#[test]
fn a_bad_spec_after_a_good_one_leaves_nothing_written() {
    let two = generate_two("validate-first", "other", "0");
    let e = two.result.expect_err("the second spec is bad");
    assert!(e.to_string().contains("field `horizon`"), "{e}");
    assert_eq!(files_in(&two.out), Vec::<String>::new(), "{e}");
}

#[test]
fn distinct_specs_are_all_written() {
    let two = generate_two("distinct", "axis_short", "5");
    let written = two.result.expect("two distinct specs");
    let out = &two.out;
    assert_eq!(
        written,
        vec![out.join("ardrone_axis.rs"), out.join("axis_short.rs")]
    );
    assert_eq!(files_in(out), ["ardrone_axis.rs", "axis_short.rs"]);
}
