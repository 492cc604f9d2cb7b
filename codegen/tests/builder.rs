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

/// A fresh folder of this test run.
fn scratch(tag: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("builder-{tag}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create a scratch folder");
    dir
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

#[test]
fn two_specs_with_one_name_are_refused_before_anything_is_written() {
    let dir = scratch("same-name");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let axis = axis_text();
    let first = write(&dir, "first.toml", &axis);
    // Another horizon, the same name: both would be `ardrone_axis.rs`.
    let second = write(
        &dir,
        "second.toml",
        &axis.replace("horizon = 20", "horizon = 10"),
    );
    let e = Builder::new()
        .spec(&first)
        .spec(&second)
        .out_dir(&out)
        .generate()
        .expect_err("two specs named ardrone_axis");
    let shown = e.to_string();
    let line = 1 + axis
        .lines()
        .position(|l| l.starts_with("name = "))
        .expect("a name line");
    assert!(
        matches!(e, fastmpc_codegen::Error::Spec(_))
            && shown.starts_with(&format!("{}:{line}:8: field `name`: ", second.display()))
            && shown.contains(&first.display().to_string()),
        "{shown}"
    );
    assert_eq!(files_in(&out), Vec::<String>::new(), "{shown}");
}

#[test]
fn a_bad_spec_after_a_good_one_leaves_nothing_written() {
    let dir = scratch("validate-first");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let axis = axis_text();
    let good = write(&dir, "good.toml", &axis);
    let bad = write(
        &dir,
        "bad.toml",
        &axis
            .replace("name = \"ardrone_axis\"", "name = \"other\"")
            .replace("horizon = 20", "horizon = 0"),
    );
    let e = Builder::new()
        .spec(&good)
        .spec(&bad)
        .out_dir(&out)
        .generate()
        .expect_err("the second spec is bad");
    assert!(e.to_string().contains("field `horizon`"), "{e}");
    assert_eq!(files_in(&out), Vec::<String>::new(), "{e}");
}

#[test]
fn distinct_specs_are_all_written() {
    let dir = scratch("distinct");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let axis = axis_text();
    let a = write(&dir, "a.toml", &axis);
    let b = write(
        &dir,
        "b.toml",
        &axis
            .replace("name = \"ardrone_axis\"", "name = \"axis_short\"")
            .replace("horizon = 20", "horizon = 5"),
    );
    let written = Builder::new()
        .spec(&a)
        .spec(&b)
        .out_dir(&out)
        .generate()
        .expect("two distinct specs");
    assert_eq!(
        written,
        vec![out.join("ardrone_axis.rs"), out.join("axis_short.rs")]
    );
    assert_eq!(files_in(&out), ["ardrone_axis.rs", "axis_short.rs"]);
}
