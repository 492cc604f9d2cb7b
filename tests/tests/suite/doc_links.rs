//! Every relative link of README.md and docs/ resolves inside the
//! repository: the file (or folder) exists, lies under the repository root,
//! and a `#fragment` names a heading of the Markdown file it points at (by
//! the forge's rule: lower case, punctuation dropped, spaces to hyphens,
//! `-1`, `-2` for repeats). Links with a scheme (`https:`) are not followed.
//! The Markdown is parsed with pulldown-cmark, so links inside code are not
//! links and reference-style links are.

use std::collections::HashSet;
use std::path::{Component, Path, PathBuf};

use pulldown_cmark::{Event, Parser, Tag, TagEnd};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .canonicalize()
        .unwrap()
}

/// README.md, runtime/README.md and every `.md` under docs/.
fn documents(root: &Path) -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|x| x == "md") {
                out.push(path);
            }
        }
    }
    let mut out = vec![root.join("README.md"), root.join("runtime/README.md")];
    walk(&root.join("docs"), &mut out);
    out.sort();
    out
}

/// The link targets of one Markdown text.
fn links(text: &str) -> Vec<String> {
    Parser::new(text)
        .filter_map(|event| match event {
            Event::Start(Tag::Link { dest_url, .. } | Tag::Image { dest_url, .. }) => {
                Some(dest_url.to_string())
            }
            _ => None,
        })
        .collect()
}

/// The anchors a forge gives the headings of one Markdown text.
fn anchors(text: &str) -> HashSet<String> {
    let mut out = HashSet::new();
    let mut heading: Option<String> = None;
    for event in Parser::new(text) {
        match event {
            Event::Start(Tag::Heading { .. }) => heading = Some(String::new()),
            Event::Text(t) | Event::Code(t) => {
                if let Some(h) = heading.as_mut() {
                    h.push_str(&t);
                }
            }
            Event::End(TagEnd::Heading(_)) => {
                let slug = slug(&heading.take().unwrap_or_default());
                let mut candidate = slug.clone();
                let mut n = 0;
                while out.contains(&candidate) {
                    n += 1;
                    candidate = format!("{slug}-{n}");
                }
                out.insert(candidate);
            }
            _ => {}
        }
    }
    out
}

fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// `path` with `.` and `..` resolved lexically (the file may not exist).
fn normalise(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            c => out.push(c),
        }
    }
    out
}

/// What is wrong with `link` in `doc`, if anything.
fn check(root: &Path, doc: &Path, link: &str) -> Option<String> {
    if link.contains("://") || link.starts_with("mailto:") {
        return None;
    }
    let (path, fragment) = link.split_once('#').unwrap_or((link, ""));
    let target = if path.is_empty() {
        doc.to_path_buf()
    } else if path.starts_with('/') {
        return Some("an absolute path: use one relative to this file".into());
    } else {
        normalise(&doc.parent().unwrap().join(path))
    };
    if !target.starts_with(root) {
        return Some("points outside the repository".into());
    }
    if !target.exists() {
        return Some(format!("{} does not exist", target.display()));
    }
    if !fragment.is_empty() && target.extension().is_some_and(|x| x == "md") {
        let text = std::fs::read_to_string(&target).unwrap();
        if !anchors(&text).contains(fragment) {
            return Some(format!("{} has no heading `#{fragment}`", target.display()));
        }
    }
    None
}

#[test]
fn every_relative_link_resolves_inside_the_repository() {
    let root = root();
    let mut problems = Vec::new();
    let mut checked = 0;
    for doc in documents(&root) {
        let text = std::fs::read_to_string(&doc).unwrap();
        for link in links(&text) {
            checked += 1;
            if let Some(problem) = check(&root, &doc, &link) {
                problems.push(format!("{}: ({link}): {problem}", doc.display()));
            }
        }
    }
    assert!(
        problems.is_empty(),
        "broken links:\n{}",
        problems.join("\n")
    );
    // The docs link to each other; finding none would mean the parse failed.
    assert!(checked > 20, "only {checked} links found");
}

#[test]
fn the_checker_finds_what_it_should() {
    let root = root();
    let doc = root.join("docs/guide.md");
    assert_eq!(check(&root, &doc, "method.md"), None);
    assert_eq!(
        check(
            &root,
            &doc,
            "method.md#5-the-target-state-and-offset-free-tracking-paper-eq-10"
        ),
        None
    );
    assert_eq!(
        check(&root, &doc, "https://crates.io/crates/clarabel"),
        None
    );
    assert!(
        check(&root, &doc, "../../outside.md")
            .unwrap()
            .contains("outside")
    );
    assert!(
        check(&root, &doc, "nothing.md")
            .unwrap()
            .contains("does not exist")
    );
    assert!(
        check(&root, &doc, "method.md#no-such-heading")
            .unwrap()
            .contains("no heading")
    );
    assert!(
        check(&root, &doc, "/etc/passwd")
            .unwrap()
            .contains("absolute")
    );
    // Headings: code spans kept, punctuation dropped, repeats numbered.
    let a = anchors("# The `Builder`: a build.rs\n## Keys\n## Keys\n");
    for expected in ["the-builder-a-buildrs", "keys", "keys-1"] {
        assert!(a.contains(expected), "{expected} not in {a:?}");
    }
}
