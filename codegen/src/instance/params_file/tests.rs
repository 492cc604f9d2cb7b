use super::*;
use crate::test_models::model;

fn error(problem: &Problem, text: &str) -> String {
    parse_params(problem, text, "p.json")
        .unwrap_err()
        .to_string()
}

#[test]
fn empty_file_gives_the_defaults() {
    for name in ["ardrone_axis", "ardrone_planar", "masses"] {
        let p = model(name);
        let params = parse_params(&p, "{}", "p.json").unwrap();
        assert_eq!(params, default_params(&p));
        check_params(&p, &params).unwrap();
    }
}

#[test]
fn defaults_put_the_vehicle_away_from_its_setpoint() {
    let p = model("ardrone_planar");
    let d = default_params(&p);
    assert_eq!(d.x0, DVector::zeros(8));
    // target at p_x = p_y = 1 (states 0 and 4), at rest
    assert!((d.target[0] - 1.0).abs() < 1e-12 && (d.target[4] - 1.0).abs() < 1e-12);
    assert!(
        d.target
            .iter()
            .enumerate()
            .all(|(i, x)| i % 4 == 0 || x.abs() < 1e-12)
    );
    // the square |p| <= 0.25 around the start
    let square = &d.polytopes[0][0];
    assert!((square.a[(1, 1)] - 1.0).abs() < 1e-15 && (square.a[(2, 0)] + 1.0).abs() < 1e-15);
    let m = model("masses");
    assert_eq!(default_params(&m).x0[0], 1.0);
    let a = model("ardrone_axis");
    assert_eq!(default_params(&a).bounds, vec![-0.25, 0.25]);
    assert_eq!(bound_name(&a, 0), "lower_p");
    assert_eq!(bound_name(&a, 1), "upper_p");
}

#[test]
fn fields_override_the_defaults() {
    let p = model("ardrone_planar");
    let text = r#"{
        "x0": [1, 0, 0, 0, 2, 0, 0, 0],
        "target": [3, 0, 0, 0, 4, 0, 0, 0],
        "polytopes": [{ "stages": [
            {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]}, {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]},
            {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]}, {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]},
            {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]}, {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]},
            {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]}, {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]},
            {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]}, {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]},
            {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]}, {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]},
            {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]}, {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]},
            {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]}, {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]},
            {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]}, {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]},
            {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [1,2,3,4]}, {"a": [[1,0],[0,1],[-1,0],[0,-1]], "b": [9,2,3,4]}
        ]}]
    }"#;
    let params = parse_params(&p, text, "p.json").unwrap();
    assert_eq!(params.x0[4], 2.0);
    assert_eq!(params.target[4], 4.0);
    assert_eq!(params.polytopes[0][19].b[0], 9.0);
    assert_eq!(params.polytopes[0][18].b[0], 1.0);

    let a = model("ardrone_axis");
    let params = parse_params(
        &a,
        r#"{"setpoint": [2], "bounds": {"upper_p": 3}}"#,
        "p.json",
    )
    .unwrap();
    assert!((params.target[0] - 2.0).abs() < 1e-12);
    assert_eq!(params.bounds, vec![-0.25, 3.0]);
}

#[test]
fn errors_name_the_file_and_the_field() {
    let a = model("ardrone_axis");
    let m = model("masses");
    let p = model("ardrone_planar");
    let cases: Vec<(&Problem, &str, &str)> = vec![
        (
            &a,
            r#"{"x0": [1, 2]}"#,
            "p.json: field `x0`: expected 4 numbers (one per state: p, v, a, u), found 2",
        ),
        (
            &a,
            r#"{"w": "none"}"#,
            "p.json:1:12: field `w`: invalid type: string \"none\", expected a sequence",
        ),
        (
            &a,
            r#"{"x9": []}"#,
            "p.json:1:5: field `x9`: unknown field `x9`, expected one of `x0`, `w`",
        ),
        (
            &a,
            r#"{"x0": [1, 2, 3, 4],"#,
            "p.json:1:20: EOF while parsing a value",
        ),
        (
            &a,
            r#"{"setpoint": [1], "target": [1, 0, 0, 0]}"#,
            "p.json: field `target`: give either `setpoint` or `target`, not both",
        ),
        (
            &m,
            r#"{"setpoint": [1]}"#,
            "p.json: field `setpoint`: the problem has no tracking cost",
        ),
        (
            &a,
            r#"{"setpoint": [1, 2]}"#,
            "p.json: field `setpoint`: expected 1 number (one per output row of C), found 2",
        ),
        (
            &a,
            r#"{"bounds": {"upper_v": 1}}"#,
            "p.json: field `bounds.upper_v`: unknown bound; expected one of lower_p, upper_p",
        ),
        (
            &m,
            r#"{"bounds": {"upper_v": 1}}"#,
            "the problem has no run-time bounds",
        ),
        (
            &a,
            r#"{"bounds": {"lower_p": 1, "upper_p": 0}}"#,
            "p.json: field `bounds.lower_p`: lower_p = 1 is above upper_p = 0",
        ),
        (
            &a,
            r#"{"bounds": {"lower_p": "x"}}"#,
            "field `bounds.lower_p`: invalid type: string",
        ),
        (
            &p,
            r#"{"polytopes": []}"#,
            "p.json: field `polytopes`: expected 1 entry (one per polytope group of the spec), found 0",
        ),
        (
            &p,
            r#"{"polytopes": [{"a": [[1, 0]], "b": [1]}]}"#,
            "p.json: field `polytopes[0].a`: expected 4 rows (the spec's `rows`), found 1",
        ),
        (
            &p,
            r#"{"polytopes": [{"a": [[1], [0, 1], [1, 0], [0, 1]], "b": [1, 1, 1, 1]}]}"#,
            "field `polytopes[0].a[0]`: expected 2 coefficients (on p_x, p_y), found 1",
        ),
        (
            &p,
            r#"{"polytopes": [{"a": [[1, 0], [0, 1], [1, 0], [0, 1]], "b": [1]}]}"#,
            "field `polytopes[0].b`: expected 4 offsets, found 1",
        ),
        (
            &p,
            r#"{"polytopes": [{"stages": []}]}"#,
            "field `polytopes[0].stages`: expected 20 entries (stages k = 1..=20), found 0",
        ),
        (
            &p,
            r#"{"polytopes": [{"b": [1, 1, 1, 1]}]}"#,
            "field `polytopes[0]`: expected either `a` and `b`",
        ),
        (
            &p,
            r#"{"polytopes": [{"a": [], "c": 1}]}"#,
            "field `polytopes[0].c`: unknown field `c`, expected one of `a`, `b`, `stages`",
        ),
    ];
    for (problem, text, expected) in cases {
        let got = error(problem, text);
        eprintln!("{got}");
        assert!(
            got.contains(expected),
            "for {text}:\n got {got}\n want {expected}"
        );
        assert!(!got.contains('\n'), "one line: {got}");
    }
}

#[test]
fn missing_file_names_the_path() {
    let a = model("ardrone_axis");
    let e = load_params(&a, "/nonexistent/params.json")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("/nonexistent/params.json: "), "{e}");
}
