//! The shipped specs as a set: `MODELS` (what the "every shipped model"
//! tests iterate over) is exactly `generated/models/*.toml`, and the
//! quadrotor's T = 20 variant is the T = 10 spec at another horizon, the one
//! model the cross-target tests leave out (`CROSS_MODELS`).

use std::collections::BTreeSet;

use fastmpc_tests::{CROSS_MODELS, MODELS, load_model, models_dir};

#[test]
fn models_lists_every_spec_in_the_folder() {
    let on_disk: BTreeSet<String> = std::fs::read_dir(models_dir())
        .expect("generated/models is readable")
        .map(|e| e.expect("a directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| p.file_stem().expect("a file name").to_string_lossy().into())
        .collect();
    let listed: BTreeSet<String> = MODELS.iter().map(|m| m.to_string()).collect();
    assert_eq!(
        listed, on_disk,
        "fastmpc_tests::MODELS against generated/models/"
    );
    for name in MODELS {
        assert_eq!(load_model(name).name, name, "{name}.toml names its module");
    }
    let cross: BTreeSet<String> = CROSS_MODELS.iter().map(|m| m.to_string()).collect();
    let left_out: Vec<&String> = listed.difference(&cross).collect();
    assert_eq!(
        left_out,
        ["crazyflie_t20"],
        "the cross-target tests leave out only the horizon variant"
    );
    assert!(cross.is_subset(&listed), "CROSS_MODELS are shipped models");
}

#[test]
fn crazyflie_t20_is_crazyflie_at_horizon_20() {
    let table = |name: &str| -> toml::Table {
        let path = models_dir().join(format!("{name}.toml"));
        let text = std::fs::read_to_string(&path).expect("the spec is readable");
        let mut table: toml::Table = text.parse().expect("the spec is TOML");
        table.remove("name");
        table
    };
    let (mut t10, mut t20) = (table("crazyflie"), table("crazyflie_t20"));
    assert_eq!(t10.remove("horizon"), Some(toml::Value::Integer(10)));
    assert_eq!(t20.remove("horizon"), Some(toml::Value::Integer(20)));
    assert_eq!(
        t10, t20,
        "crazyflie_t20.toml differs from crazyflie.toml beyond name and horizon"
    );
}
