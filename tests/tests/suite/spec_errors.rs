//! Malformed specs: each error names the file, the field path, the line and
//! column of the offending text (checked against the text found there), and
//! what was expected. Every case is a valid base spec edited in one place.
//! Then: random edits of the shipped specs never make parsing panic.

use std::panic::{AssertUnwindSafe, catch_unwind};

use fastmpc_codegen::spec::parse;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const FILE: &str = "axis.toml";

/// The AR.Drone axis model, shortened; line numbers below refer to it.
const BASE: &str = r#"name = "axis"
horizon = 20

[model]
kind = "continuous"
dt = 0.05
a = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -2.857, -5.714]]
b = [[0.0], [0.0], [34.29]]
c = [[1.0, 0.0, 0.0]]
states = ["p", "v", "a"]
inputs = ["u"]
input_rate = true

[cost]
q = [1.0, 0.2, 0.01, 0.05]
r = [0.5]

[[boxes]]
on = "v"
lower = -0.5
upper = 0.5
soft = { rho1 = 100.0, rho2 = 1000.0 }

[[boxes]]
on = "u"
lower = -0.37
upper = 0.37

[[boxes]]
on = "p"
lower = "runtime"
upper = "runtime"

[[terminal]]
on = "v"
value = 0.0

[solver]
iterations = 6
kappa = 0.01
"#;

/// The base with the first `find` replaced by `replace`.
fn edited(find: &str, replace: &str) -> String {
    assert!(BASE.contains(find), "the base has no {find:?}");
    BASE.replacen(find, replace, 1)
}

/// `text` is rejected with an error on `field`, at `at` = (line, column, the
/// text that starts there) or nowhere in particular, whose message contains `says`.
fn check(text: &str, field: &str, at: Option<(usize, usize, &str)>, says: &str) {
    let e = parse(text, FILE).expect_err("the edited spec must be rejected");
    let shown = e.to_string();
    assert_eq!(e.file, FILE, "{shown}");
    assert_eq!(e.field, field, "{shown}");
    match at {
        Some((line, column, token)) => {
            assert_eq!(e.line_col, Some((line, column)), "{shown}");
            let here: String = text
                .lines()
                .nth(line - 1)
                .expect("the line exists")
                .chars()
                .skip(column - 1)
                .collect();
            assert!(
                here.starts_with(token),
                "{shown}: at {line}:{column} the text is {here:?}, expected {token:?}"
            );
            assert!(
                shown.starts_with(&format!("{FILE}:{line}:{column}: ")),
                "{shown}"
            );
        }
        None => {
            assert_eq!(e.line_col, None, "{shown}");
            assert!(shown.starts_with(&format!("{FILE}: ")), "{shown}");
        }
    }
    if !field.is_empty() {
        assert!(shown.contains(&format!("field `{field}`: ")), "{shown}");
    }
    assert!(e.message.contains(says), "{shown}\ndoes not say {says:?}");
}

#[test]
fn the_base_spec_is_valid() {
    let p = parse(BASE, FILE).expect("the base parses");
    assert_eq!((p.nx(), p.nu(), p.horizon), (4, 1, 20));
}

// ---- keys: unknown, missing, duplicate; TOML syntax ------------------------

#[test]
fn unknown_top_level_key() {
    check(
        &edited("horizon = 20", "horizon = 20\nhorizn = 3"),
        "horizn",
        Some((3, 1, "horizn")),
        "unknown field `horizn`, expected one of `name`, `horizon`",
    );
}

#[test]
fn unknown_key_in_a_nested_inline_table() {
    check(
        &edited("rho2 = 1000.0 }", "rho2 = 1000.0, rho3 = 1.0 }"),
        "boxes[0].soft.rho3",
        Some((22, 39, "rho3")),
        "unknown field `rho3`, expected `rho1` or `rho2`",
    );
}

#[test]
fn unknown_model_key() {
    check(
        &edited("input_rate = true", "input_rate = true\ninput_rates = true"),
        "model.input_rates",
        Some((13, 1, "input_rates")),
        "unknown field `input_rates`, expected one of `kind`, `dt`, `a`, `b`",
    );
}

#[test]
fn unknown_solver_setting() {
    check(
        &edited("kappa = 0.01", "kappa = 0.01\ntolerance = 1e-6"),
        "solver.tolerance",
        Some((41, 1, "tolerance")),
        "unknown field `tolerance`, expected one of `iterations`, `kappa`",
    );
}

#[test]
fn missing_top_level_field_has_no_place() {
    check(
        &edited("horizon = 20\n", ""),
        "horizon",
        None,
        "missing; expected a value for the required key `horizon`",
    );
}

#[test]
fn missing_field_points_at_its_table() {
    check(
        &edited("kind = \"continuous\"\n", ""),
        "model.kind",
        Some((4, 1, "[model]")),
        "required key `kind`",
    );
}

#[test]
fn missing_field_in_the_second_box() {
    check(
        &edited("on = \"u\"\n", ""),
        "boxes[1].on",
        Some((24, 1, "[[boxes]]")),
        "required key `on`",
    );
}

#[test]
fn missing_penalty_of_a_soft_box() {
    check(
        &edited(", rho2 = 1000.0 }", " }"),
        "boxes[0].soft.rho2",
        Some((22, 8, "{ rho1")),
        "required key `rho2`",
    );
}

#[test]
fn duplicate_key_is_a_toml_error() {
    check(
        &edited("horizon = 20", "horizon = 20\nhorizon = 21"),
        "",
        Some((3, 1, "horizon = 21")),
        "invalid TOML: duplicate key `horizon`",
    );
}

#[test]
fn unclosed_array_is_a_toml_error() {
    check(
        &edited("-5.714]]", "-5.714]"),
        "",
        Some((8, 1, "b = ")),
        "invalid TOML: missing comma between array elements",
    );
}

// ---- wrong types -----------------------------------------------------------

#[test]
fn horizon_as_a_string() {
    check(
        &edited("horizon = 20", "horizon = \"20\""),
        "horizon",
        Some((2, 11, "\"20\"")),
        "invalid type: string \"20\", expected a non-negative integer",
    );
}

#[test]
fn negative_horizon() {
    check(
        &edited("horizon = 20", "horizon = -1"),
        "horizon",
        Some((2, 11, "-1")),
        "invalid value: integer `-1`, expected a non-negative integer",
    );
}

#[test]
fn string_inside_a_matrix() {
    check(
        &edited("[[0.0, 1.0, 0.0]", "[[0.0, \"x\", 0.0]"),
        "model.a[0][1]",
        Some((7, 12, "\"x\"")),
        "invalid type: string \"x\", expected a number",
    );
}

#[test]
fn unknown_model_kind() {
    check(
        &edited("kind = \"continuous\"", "kind = \"cont\""),
        "model.kind",
        Some((5, 8, "\"cont\"")),
        "unknown variant `cont`, expected `continuous` or `discrete`",
    );
}

#[test]
fn solver_precision_f32_is_read_and_others_refused() {
    let p = parse(
        &edited("kappa = 0.01", "kappa = 0.01\nprecision = \"f32\""),
        FILE,
    )
    .expect("f32 parses");
    assert_eq!(
        p.settings.precision,
        fastmpc_codegen::spec::problem::Precision::F32
    );
    assert_eq!(
        parse(BASE, FILE).expect("the base").settings.precision,
        fastmpc_codegen::spec::problem::Precision::F64,
        "the default"
    );
    check(
        &edited("kappa = 0.01", "kappa = 0.01\nprecision = \"f16\""),
        "solver.precision",
        Some((41, 13, "\"f16\"")),
        "unknown variant `f16`, expected `f64` or `f32`",
    );
}

#[test]
fn model_kind_as_a_number() {
    check(
        &edited("kind = \"continuous\"", "kind = 3"),
        "model.kind",
        Some((5, 8, "3")),
        "expected \"continuous\" or \"discrete\"",
    );
}

#[test]
fn flag_as_a_string() {
    check(
        &edited("input_rate = true", "input_rate = \"yes\""),
        "model.input_rate",
        Some((12, 14, "\"yes\"")),
        "invalid type: string \"yes\", expected a boolean",
    );
}

#[test]
fn weight_entry_of_the_wrong_type() {
    check(
        &edited("q = [1.0, 0.2,", "q = [1.0, \"x\","),
        "cost.q[1]",
        Some((15, 11, "\"x\"")),
        "expected a number (a diagonal entry) or an array of numbers (a row)",
    );
}

#[test]
fn bound_of_the_wrong_type() {
    check(
        &edited("lower = \"runtime\"", "lower = true"),
        "boxes[2].lower",
        Some((31, 9, "true")),
        "expected a number or the string \"runtime\"",
    );
}

#[test]
fn soft_penalties_not_a_table() {
    check(
        &edited("soft = { rho1 = 100.0, rho2 = 1000.0 }", "soft = 3"),
        "boxes[0].soft",
        Some((22, 8, "3")),
        "expected a table { rho1 = <number>, rho2 = <number> }",
    );
}

// ---- horizon and name ------------------------------------------------------

#[test]
fn horizon_zero() {
    check(
        &edited("horizon = 20", "horizon = 0"),
        "horizon",
        Some((2, 11, "0")),
        "expected a horizon of 1 to 1000 stages, found 0",
    );
}

#[test]
fn huge_horizon() {
    check(
        &edited("horizon = 20", "horizon = 100000000"),
        "horizon",
        Some((2, 11, "100000000")),
        "expected a horizon of 1 to 1000 stages, found 100000000",
    );
}

#[test]
fn name_not_an_identifier() {
    check(
        &edited("name = \"axis\"", "name = \"Axis-1\""),
        "name",
        Some((1, 8, "\"Axis-1\"")),
        "expected an identifier of lower-case letters, digits and `_`",
    );
}

#[test]
fn name_is_a_keyword() {
    check(
        &edited("name = \"axis\"", "name = \"static\""),
        "name",
        Some((1, 8, "\"static\"")),
        "\"static\" is a Rust and C keyword",
    );
}

/// C99 to C23 keywords (and the macro spellings of the standard headers)
/// were accepted and then refused by `generate --lang c`; one list now.
#[test]
fn name_is_a_c99_to_c23_keyword() {
    for name in [
        "bool",
        "alignas",
        "alignof",
        "static_assert",
        "thread_local",
        "true",
        "false",
        "nullptr",
        "constexpr",
        "typeof",
        "complex",
        "noreturn",
        "xor",
    ] {
        check_name(name, "C keyword; expected another name");
    }
}

/// The base named `name` is refused at its `name` with a message that says `says`.
fn check_name(name: &str, says: &str) {
    check(
        &edited("name = \"axis\"", &format!("name = \"{name}\"")),
        "name",
        Some((1, 8, &format!("\"{name}\""))),
        says,
    );
}

/// A spec named like a C standard header would shadow it (the emitted folder
/// is an include directory); `example_main` would overwrite the example;
/// `libm` clashes with the crate the emitted Rust calls.
#[test]
fn name_the_emitted_code_uses_itself() {
    for name in [
        "math",
        "stdio",
        "stdlib",
        "string",
        "time",
        "example_main",
        "libm",
        "core",
    ] {
        check_name(
            name,
            &format!("\"{name}\" is a name the emitted code uses itself"),
        );
    }
}

#[test]
fn state_named_like_a_c23_keyword() {
    check(
        &edited(
            "states = [\"p\", \"v\", \"a\"]",
            "states = [\"p\", \"v\", \"bool\"]",
        ),
        "model.states[2]",
        Some((10, 10, "[\"p\"")),
        "\"bool\" is a C keyword",
    );
}

// ---- model -----------------------------------------------------------------

#[test]
fn nan_in_the_model() {
    check(
        &edited("-2.857", "nan"),
        "model.a[2][1]",
        Some((7, 46, "nan")),
        "expected a finite number, found NaN",
    );
}

#[test]
fn infinity_in_the_input_matrix() {
    check(
        &edited("34.29", "-inf"),
        "model.b[2][0]",
        Some((8, 21, "-inf")),
        "expected a finite number, found -inf",
    );
}

#[test]
fn empty_matrix() {
    check(
        &edited(
            "a = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -2.857, -5.714]]",
            "a = [[]]",
        ),
        "model.a",
        Some((7, 5, "[[]]")),
        "expected a non-empty matrix",
    );
}

#[test]
fn ragged_matrix() {
    check(
        &edited("[0.0, 0.0, 1.0]", "[0.0, 1.0]"),
        "model.a[1]",
        Some((7, 23, "[0.0, 1.0]")),
        "expected 3 entries like row 0, found 2",
    );
}

#[test]
fn state_matrix_not_square() {
    check(
        &edited(", [0.0, -2.857, -5.714]]", "]"),
        "model.a",
        Some((7, 5, "[[0.0")),
        "expected a square matrix (one row and one column per state), found 2x3",
    );
}

#[test]
fn input_matrix_with_too_few_rows() {
    check(
        &edited("b = [[0.0], [0.0], [34.29]]", "b = [[0.0], [34.29]]"),
        "model.b",
        Some((8, 5, "[[0.0]")),
        "expected 3 rows (one per state, like `a`), found 2",
    );
}

#[test]
fn output_matrix_with_too_few_columns() {
    check(
        &edited("c = [[1.0, 0.0, 0.0]]", "c = [[1.0, 0.0]]"),
        "model.c",
        Some((9, 5, "[[1.0")),
        "expected 3 columns (one per state), found 2",
    );
}

#[test]
fn continuous_model_without_dt() {
    check(
        &edited("dt = 0.05\n", ""),
        "model.dt",
        Some((5, 8, "\"continuous\"")),
        "missing; expected the sample time `dt` in seconds for a continuous model",
    );
}

#[test]
fn zero_sample_time() {
    check(
        &edited("dt = 0.05", "dt = 0"),
        "model.dt",
        Some((6, 6, "0")),
        "expected a positive, finite sample time in seconds, found 0",
    );
}

#[test]
fn discrete_model_with_dt() {
    check(
        &edited("kind = \"continuous\"", "kind = \"discrete\""),
        "model.dt",
        Some((6, 6, "0.05")),
        "expected no `dt` for a discrete model",
    );
}

#[test]
fn sample_time_too_long_for_the_matrix_exponential() {
    check(
        &edited("dt = 0.05", "dt = 1e6"),
        "model.a",
        Some((7, 5, "[[0.0")),
        "`a * dt` is too large to discretise",
    );
}

#[test]
fn wrong_number_of_state_names() {
    check(
        &edited("states = [\"p\", \"v\", \"a\"]", "states = [\"p\", \"v\"]"),
        "model.states",
        Some((10, 10, "[\"p\"")),
        "expected 3 names (one per row of `a`), found 2",
    );
}

#[test]
fn duplicate_state_names() {
    check(
        &edited(
            "states = [\"p\", \"v\", \"a\"]",
            "states = [\"p\", \"p\", \"a\"]",
        ),
        "model.states[1]",
        Some((10, 10, "[\"p\"")),
        "`p` appears twice; expected distinct names",
    );
}

#[test]
fn state_named_like_the_input_that_becomes_a_state() {
    check(
        &edited(
            "states = [\"p\", \"v\", \"a\"]",
            "states = [\"p\", \"v\", \"u\"]",
        ),
        "model.inputs",
        Some((11, 10, "[\"u\"]")),
        "the name `u` would stand for both state `u` and the applied input `u`",
    );
}

#[test]
fn state_named_like_an_input_change() {
    check(
        &edited(
            "states = [\"p\", \"v\", \"a\"]",
            "states = [\"p\", \"v\", \"du\"]",
        ),
        "model.inputs",
        Some((11, 10, "[\"u\"]")),
        "the name `du` would stand for both state `du` and the change `du` of input `u`",
    );
}

#[test]
fn state_name_not_an_identifier() {
    check(
        &edited(
            "states = [\"p\", \"v\", \"a\"]",
            "states = [\"p\", \"V\", \"a\"]",
        ),
        "model.states[1]",
        Some((10, 10, "[\"p\"")),
        "expected a lower-case identifier",
    );
}

#[test]
fn zero_axes() {
    check(
        &edited("input_rate = true", "input_rate = true\naxes = 0"),
        "model.axes",
        Some((13, 8, "0")),
        "expected 1 to 16 axes, found 0",
    );
}

#[test]
fn axis_names_not_one_per_axis() {
    check(
        &edited(
            "input_rate = true",
            "input_rate = true\naxes = 2\naxis_names = [\"x\"]",
        ),
        "model.axis_names",
        Some((14, 14, "[\"x\"]")),
        "expected 2 names (one per axis), found 1",
    );
}

#[test]
fn suffixed_names_that_clash() {
    // Axis `x` of state `p` is `p_x`, which is already a state of the axis.
    check(
        &edited(
            "states = [\"p\", \"v\", \"a\"]\ninputs = [\"u\"]\ninput_rate = true",
            "states = [\"p\", \"v\", \"p_x\"]\ninputs = [\"u\"]\ninput_rate = true\naxes = 2",
        ),
        "model.states",
        Some((10, 10, "[\"p\"")),
        "the name `p_x` would stand for both state `p_x` and `p` of axis `x`",
    );
}

// ---- cost ------------------------------------------------------------------

#[test]
fn weight_of_the_wrong_length() {
    check(
        &edited("q = [1.0, 0.2, 0.01, 0.05]", "q = [1.0, 0.2]"),
        "cost.q",
        Some((15, 5, "[1.0, 0.2]")),
        "expected 4 diagonal entries (one per state of one axis: p, v, a, u) or a 4x4 matrix, \
         found 2 entries",
    );
}

#[test]
fn negative_diagonal_state_weight() {
    check(
        &edited("q = [1.0, 0.2,", "q = [1.0, -0.2,"),
        "cost.q[1]",
        Some((15, 11, "-0.2")),
        "expected a non-negative diagonal entry (a positive semi-definite weight), found -0.2",
    );
}

#[test]
fn state_weight_not_positive_semi_definite() {
    check(
        &edited(
            "q = [1.0, 0.2, 0.01, 0.05]",
            "q = [[1, 2, 0, 0], [2, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",
        ),
        "cost.q",
        Some((15, 5, "[[1, 2")),
        "expected a positive semi-definite matrix; its smallest eigenvalue is -1.000e0",
    );
}

#[test]
fn state_weight_not_symmetric() {
    check(
        &edited(
            "q = [1.0, 0.2, 0.01, 0.05]",
            "q = [[1, 0, 0, 0], [0.5, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",
        ),
        "cost.q[1][0]",
        Some((15, 21, "0.5")),
        "expected a symmetric matrix: [1][0] is 0.5 but [0][1] is 0",
    );
}

#[test]
fn weight_mixing_numbers_and_rows() {
    check(
        &edited("q = [1.0, 0.2,", "q = [1.0, [0.2],"),
        "cost.q",
        Some((15, 5, "[1.0, [0.2]")),
        "found a mix of numbers and rows",
    );
}

#[test]
fn input_weight_zero_is_not_positive_definite() {
    check(
        &edited("r = [0.5]", "r = [0.0]"),
        "cost.r[0]",
        Some((16, 6, "0.0")),
        "expected a positive diagonal entry (a positive definite weight), found 0",
    );
}

#[test]
fn input_weight_matrix_not_positive_definite() {
    check(
        &edited("r = [0.5]", "r = [[-1.0]]"),
        "cost.r",
        Some((16, 5, "[[-1.0]]")),
        "expected a positive definite matrix; its smallest eigenvalue is -1.000e0",
    );
}

#[test]
fn nan_input_weight() {
    check(
        &edited("r = [0.5]", "r = [nan]"),
        "cost.r[0]",
        Some((16, 6, "nan")),
        "expected a finite number, found NaN",
    );
}

// ---- boxes -----------------------------------------------------------------

#[test]
fn lower_bound_above_upper_bound() {
    check(
        &edited("lower = -0.37", "lower = 0.5"),
        "boxes[1].lower",
        Some((26, 9, "0.5")),
        "lower bound 0.5 is above upper bound 0.37; expected lower <= upper",
    );
}

#[test]
fn hard_box_without_interior() {
    check(
        &edited("lower = -0.37", "lower = 0.37"),
        "boxes[1].lower",
        Some((26, 9, "0.37")),
        "leaves no interior for the barrier; expected lower < upper (or a soft box)",
    );
}

#[test]
fn hard_boxes_that_do_not_overlap() {
    check(
        &edited(
            "upper = 0.37\n",
            "upper = 0.37\n\n[[boxes]]\non = \"u\"\nlower = 0.5\n",
        ),
        "boxes[2].on",
        Some((30, 6, "\"u\"")),
        "the hard bounds on `u` of boxes[1] and boxes[2] leave no interior (0.5 <= u <= 0.37)",
    );
}

#[test]
fn box_on_an_unknown_name() {
    check(
        &edited("on = \"v\"", "on = \"w\""),
        "boxes[0].on",
        Some((19, 6, "\"w\"")),
        "unknown variable \"w\"; expected a state (p, v, a, u) or an input change (du)",
    );
}

#[test]
fn box_naming_a_variable_twice() {
    check(
        &edited("on = \"v\"", "on = [\"v\", \"a\", \"v\"]"),
        "boxes[0].on[2]",
        Some((19, 6, "[\"v\"")),
        "`v` is named twice",
    );
}

#[test]
fn box_without_bounds() {
    check(
        &edited("lower = -0.37\nupper = 0.37\n", ""),
        "boxes[1]",
        Some((25, 6, "\"u\"")),
        "expected `lower`, `upper` or both",
    );
}

#[test]
fn misspelt_runtime_bound() {
    check(
        &edited("lower = \"runtime\"", "lower = \"runtim\""),
        "boxes[2].lower",
        Some((31, 9, "\"runtim\"")),
        "expected a number or \"runtime\", found \"runtim\"",
    );
}

#[test]
fn infinite_bound() {
    check(
        &edited("lower = -0.37", "lower = -inf"),
        "boxes[1].lower",
        Some((26, 9, "-inf")),
        "expected a finite number or \"runtime\", found -inf",
    );
}

#[test]
fn negative_penalty() {
    check(
        &edited("rho1 = 100.0", "rho1 = -1.0"),
        "boxes[0].soft.rho1",
        Some((22, 17, "-1.0")),
        "expected a finite, non-negative penalty, found -1",
    );
}

#[test]
fn soft_box_without_any_penalty() {
    check(
        &edited("rho1 = 100.0, rho2 = 1000.0", "rho1 = 0, rho2 = 0"),
        "boxes[0].soft",
        Some((22, 8, "{ rho1")),
        "expected a positive rho1 or rho2",
    );
}

// ---- polytopes -------------------------------------------------------------

/// The base with a polytope group appended.
fn with_polytope(on: &str, rows: &str) -> String {
    format!("{BASE}\n[[polytopes]]\non = {on}\nrows = {rows}\n")
}

#[test]
fn polytope_with_no_rows() {
    check(
        &with_polytope("[\"p\"]", "0"),
        "polytopes[0].rows",
        Some((44, 8, "0")),
        "expected 1 to 100 rows per stage, found 0",
    );
}

#[test]
fn polytope_with_too_many_rows() {
    check(
        &with_polytope("[\"p\"]", "18446744073709551615"),
        "polytopes[0].rows",
        Some((44, 8, "18446744073709551615")),
        "expected 1 to 100 rows per stage, found 18446744073709551615",
    );
}

#[test]
fn polytope_on_an_input_change() {
    check(
        &with_polytope("[\"p\", \"du\"]", "4"),
        "polytopes[0].on",
        Some((43, 6, "[\"p\"")),
        "expected states (polytope rows act on x(1..T)), `du` is an input change",
    );
}

#[test]
fn polytope_on_nothing() {
    check(
        &with_polytope("[]", "4"),
        "polytopes[0].on",
        Some((43, 6, "[]")),
        "expected at least one variable name",
    );
}

// ---- terminal --------------------------------------------------------------

#[test]
fn terminal_equality_contradicting_a_hard_bound() {
    check(
        &edited(
            "value = 0.0\n",
            "value = 0.0\n\n[[terminal]]\non = \"u\"\nvalue = 0.5\n",
        ),
        "terminal[1].value",
        Some((40, 9, "0.5")),
        "u(T) = 0.5 contradicts the hard bound of boxes[1] (-0.37 <= u <= 0.37); \
         expected a value strictly inside it",
    );
}

#[test]
fn terminal_equality_on_the_hard_bound_itself() {
    // On the boundary the barrier has no interior at x(T) either.
    check(
        &edited(
            "value = 0.0\n",
            "value = 0.0\n\n[[terminal]]\non = \"u\"\nvalue = 0.37\n",
        ),
        "terminal[1].value",
        Some((40, 9, "0.37")),
        "contradicts the hard bound of boxes[1]",
    );
}

#[test]
fn terminal_equality_on_an_input_change() {
    check(
        &edited("on = \"v\"\nvalue", "on = \"du\"\nvalue"),
        "terminal[0].on",
        Some((35, 6, "\"du\"")),
        "expected a state (terminal equalities act on x(T)), `du` is an input change",
    );
}

#[test]
fn two_terminal_equalities_on_one_state() {
    check(
        &edited(
            "value = 0.0\n",
            "value = 0.0\n\n[[terminal]]\non = \"v\"\nvalue = 0.1\n",
        ),
        "terminal[1].on",
        Some((39, 6, "\"v\"")),
        "`v` already has a terminal equality; expected one per state",
    );
}

#[test]
fn nan_terminal_value() {
    check(
        &edited("value = 0.0", "value = nan"),
        "terminal[0].value",
        Some((36, 9, "nan")),
        "expected a finite number, found NaN",
    );
}

// ---- solver settings -------------------------------------------------------

#[test]
fn zero_iterations() {
    check(
        &edited("iterations = 6", "iterations = 0"),
        "solver.iterations",
        Some((39, 14, "0")),
        "expected 1 to 100 Newton iterations, found 0",
    );
}

#[test]
fn zero_barrier_weight() {
    check(
        &edited("kappa = 0.01", "kappa = 0"),
        "solver.kappa",
        Some((40, 9, "0")),
        "expected a positive, finite barrier weight, found 0",
    );
}

#[test]
fn line_search_shrink_factor_out_of_range() {
    check(
        &edited("kappa = 0.01", "kappa = 0.01\nbeta = 1.5"),
        "solver.beta",
        Some((41, 8, "1.5")),
        "expected 0 < beta < 1, found 1.5",
    );
}

#[test]
fn nan_line_search_constant() {
    check(
        &edited("kappa = 0.01", "kappa = 0.01\nalpha = nan"),
        "solver.alpha",
        Some((41, 9, "nan")),
        "expected 0 < alpha < 0.5, found NaN",
    );
}

// ---- what valid names mean -------------------------------------------------

#[test]
fn axis_level_names_apply_to_every_axis_and_runtime_bounds_become_slots() {
    let two_axes = edited("input_rate = true", "input_rate = true\naxes = 2");
    let p = parse(&two_axes, FILE).unwrap_or_else(|e| panic!("{e}"));
    let labels: Vec<&str> = p.bound_slots.iter().map(|s| s.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "lower bound on p_x",
            "upper bound on p_x",
            "lower bound on p_y",
            "upper bound on p_y"
        ]
    );
    // `v` on both axes (soft), `u` on both (hard): two rows each per axis.
    let on: Vec<&str> = p.rows.iter().map(|r| r.label.as_str()).collect();
    assert_eq!(
        &on[..4],
        [
            "lower bound on v_x",
            "upper bound on v_x",
            "lower bound on v_y",
            "upper bound on v_y"
        ]
    );
    // The terminal `v` is both axes' velocity.
    let fixed: Vec<usize> = p.terminal.iter().map(|t| t.state).collect();
    assert_eq!(fixed, [1, 5]);

    // A suffixed name picks one axis.
    let one_axis_only = two_axes.replacen("on = \"p\"", "on = \"p_y\"", 1);
    let p = parse(&one_axis_only, FILE).unwrap_or_else(|e| panic!("{e}"));
    let labels: Vec<&str> = p.bound_slots.iter().map(|s| s.label.as_str()).collect();
    assert_eq!(labels, ["lower bound on p_y", "upper bound on p_y"]);
}

// ---- random edits ----------------------------------------------------------

/// Values that a random edit writes in place of a number or a string.
const REPLACEMENTS: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1",
    "0.5",
    "1e308",
    "-1e308",
    "1e-320",
    "99999999999999999999",
    "18446744073709551615",
    "\"7\"",
    "\"\"",
    "\"runtime\"",
    "\"p\"",
    "\"u\"",
    "\"du\"",
    "\"v_x\"",
    "true",
    "[]",
    "[[]]",
    "[1.0]",
    "[[1.0]]",
    "{}",
    "{ rho1 = 1.0 }",
];

/// Whole lines that a random edit inserts.
const LINES: &[&str] = &[
    "horizon = 0",
    "axes = 3",
    "axes = 1000000",
    "kind = \"discrete\"",
    "input_rate = false",
    "input_rate = true",
    "dt = 1e9",
    "qf = [[1, 2], [3, 4]]",
    "[[boxes]]\non = \"p\"\nlower = 1\nupper = 0",
    "[[boxes]]\non = [\"v\", \"v\"]\nupper = 1",
    "[[terminal]]\non = \"u\"\nvalue = 9",
    "[[terminal]]\non = \"p\"",
    "[[polytopes]]\non = [\"p\"]\nrows = 3",
    "[[polytopes]]\non = [\"p_x\", \"p_y\"]\nrows = 100000",
    "[solver]\niterations = 1000",
    "[model]",
    "x = ",
    "]",
];

/// Byte ranges of the numbers and the strings in `text`.
fn tokens(text: &str) -> Vec<(usize, usize)> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        let starts_number = (c.is_ascii_digit() || c == b'-')
            && (i == 0 || !(bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_'));
        if c == b'"' {
            let end = text[i + 1..].find('"').map_or(bytes.len(), |j| i + j + 2);
            out.push((i, end));
            i = end;
        } else if starts_number {
            let mut end = i + 1;
            while end < bytes.len()
                && (bytes[end].is_ascii_digit() || b".eE+-_".contains(&bytes[end]))
            {
                end += 1;
            }
            out.push((i, end));
            i = end;
        } else {
            i += 1;
        }
    }
    out
}

/// One random edit of a spec: a value, a line, or the text itself.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let pick = |rng: &mut ChaCha8Rng, n: usize| rng.random_range(0..n.max(1));
    // Mostly values, so that most edits stay valid TOML and reach validation.
    match rng.random_range(0..20) {
        0..10 => {
            let toks = tokens(text);
            if toks.is_empty() {
                return text.to_string();
            }
            let (start, end) = toks[pick(rng, toks.len())];
            let value = REPLACEMENTS[pick(rng, REPLACEMENTS.len())];
            format!("{}{value}{}", &text[..start], &text[end..])
        }
        10..13 => {
            if !lines.is_empty() {
                lines.remove(pick(rng, lines.len()));
            }
            lines.join("\n")
        }
        13..16 => {
            let i = pick(rng, lines.len());
            let line = LINES[pick(rng, LINES.len())].to_string();
            lines.insert(i.min(lines.len()), line);
            lines.join("\n")
        }
        16 => {
            if !lines.is_empty() {
                let (i, j) = (pick(rng, lines.len()), pick(rng, lines.len()));
                lines.swap(i, j);
            }
            lines.join("\n")
        }
        17 | 18 => {
            if !lines.is_empty() {
                let i = pick(rng, lines.len());
                lines.insert(i, lines[i].clone());
            }
            lines.join("\n")
        }
        _ => {
            // Cut the text short at a character boundary.
            let mut cut = pick(rng, text.len());
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            text[..cut].to_string()
        }
    }
}

#[test]
fn random_edits_of_the_shipped_specs_never_panic() {
    let mut rng = ChaCha8Rng::seed_from_u64(4790);
    for model in fastmpc_tests::MODELS {
        let path = format!(
            "{}/../generated/models/{model}.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        let text = std::fs::read_to_string(&path).expect("shipped spec is readable");
        let file = format!("{model}.toml");
        assert!(parse(&text, &file).is_ok(), "{model} must parse unedited");
        let (mut accepted, mut rejected) = (0, 0);
        for _ in 0..600 {
            let mut edited = text.clone();
            for _ in 0..rng.random_range(1..=2) {
                edited = mutate(&edited, &mut rng);
            }
            let outcome = catch_unwind(AssertUnwindSafe(|| parse(&edited, &file)));
            match outcome {
                Err(_) => panic!("parsing panicked on this edit of {model}:\n{edited}"),
                Ok(Ok(_)) => accepted += 1,
                Ok(Err(e)) => {
                    let shown = e.to_string();
                    assert!(shown.starts_with(&format!("{file}:")), "{shown}");
                    assert!(!e.message.is_empty(), "{shown}");
                    // Either the field is named or the place is known.
                    assert!(!e.field.is_empty() || e.line_col.is_some(), "{shown}");
                    rejected += 1;
                }
            }
        }
        // Both outcomes occur: the edits are neither all harmless nor all fatal.
        assert!(
            accepted > 0 && rejected > 0,
            "{model}: {accepted} accepted, {rejected} rejected"
        );
    }
}

// ---- issue 20: run-time model, weights and reference ------------------------

/// The base as a discrete model (a run-time model is discrete).
fn discrete(model_extra: &str, cost_extra: &str) -> String {
    let text = edited(
        "kind = \"continuous\"\ndt = 0.05\n",
        "kind = \"discrete\"\n",
    );
    let text = text.replacen(
        "input_rate = true\n",
        &format!("input_rate = true\n{model_extra}"),
        1,
    );
    text.replacen("r = [0.5]\n", &format!("r = [0.5]\n{cost_extra}"), 1)
}

#[test]
fn runtime_forms_are_accepted() {
    let text = discrete(
        "runtime = [\"a\", \"b\"]\ntime_varying = true\npattern_a = [[0, 0, 1], [0, 0, 0], [0, 0, 0]]\n",
        "runtime = [\"q\", \"r\"]\nreference = \"per_stage\"\n",
    );
    let p = parse(&text, FILE).unwrap_or_else(|e| panic!("{e}"));
    let rt = &p.runtime;
    assert!(rt.a && rt.b && rt.time_varying && rt.q && rt.r && rt.qf_follows_q);
    assert!(rt.per_stage_reference && !rt.qf);
    // a[0][2] is zero in the nominal model and in the pattern.
    assert!(rt.pattern_a[2] && !rt.pattern_a[0] && rt.pattern_a[1]);
}

#[test]
fn runtime_model_of_a_continuous_spec() {
    let text = edited(
        "input_rate = true\n",
        "input_rate = true\nruntime = [\"a\"]\n",
    );
    check(
        &text,
        "model.runtime",
        Some((13, 12, "\"a\"")),
        "expected kind = \"discrete\"",
    );
}

#[test]
fn runtime_model_key_unknown_or_twice() {
    let text = discrete("runtime = [\"a\", \"c\"]\n", "");
    check(
        &text,
        "model.runtime[1]",
        Some((12, 17, "\"c\"")),
        "expected one of \"a\", \"b\"",
    );
    let text = discrete("runtime = [\"b\", \"b\"]\n", "");
    check(
        &text,
        "model.runtime[1]",
        Some((12, 17, "\"b\"")),
        "appears twice",
    );
}

#[test]
fn time_varying_without_a_runtime_matrix() {
    let text = discrete("time_varying = true\n", "");
    check(
        &text,
        "model.time_varying",
        Some((12, 16, "true")),
        "needs a run-time matrix",
    );
}

#[test]
fn pattern_of_a_fixed_matrix_or_not_zero_one() {
    let text = discrete("pattern_a = [[0, 0, 1], [0, 0, 0], [0, 0, 0]]\n", "");
    check(
        &text,
        "model.pattern_a",
        Some((12, 13, "[[0")),
        "a pattern is for a run-time matrix",
    );
    let text = discrete(
        "runtime = [\"a\"]\npattern_a = [[0, 0, 2], [0, 0, 0], [0, 0, 0]]\n",
        "",
    );
    check(
        &text,
        "model.pattern_a[0][2]",
        Some((13, 21, "2]")),
        "expected 0 or 1",
    );
    let text = discrete(
        "runtime = [\"a\"]\npattern_a = [[0, 0], [0, 0], [0, 0]]\n",
        "",
    );
    check(
        &text,
        "model.pattern_a",
        Some((13, 13, "[[0")),
        "expected 3x3",
    );
}

#[test]
fn runtime_weight_full_or_qf_unwritten() {
    let text = discrete("", "runtime = [\"qf\"]\n");
    check(
        &text,
        "cost.runtime",
        Some((16, 12, "\"qf\"")),
        "needs a terminal weight of its own",
    );
    let text = discrete("", "runtime = [\"r\"]\n").replacen("r = [0.5]", "r = [[0.5]]", 1);
    check(
        &text,
        "cost.r",
        Some((15, 5, "[[0.5]]")),
        "a run-time weight is diagonal",
    );
}

#[test]
fn per_stage_reference_without_tracking() {
    let text = discrete("", "tracking = false\nreference = \"per_stage\"\n");
    check(
        &text,
        "cost.reference",
        Some((17, 13, "\"per_stage\"")),
        "expected tracking = true",
    );
    let text = discrete("", "reference = \"stages\"\n");
    check(
        &text,
        "cost.reference",
        Some((16, 13, "\"stages\"")),
        "expected \"per_stage\" or \"per_solve\"",
    );
}
