//! The safe MuJoCo wrapper: loading, errors, and the 2.2.2 specifics the
//! environment relies on.

use std::path::Path;

use sim::mujoco::{Data, Model, MujocoError};

const PENDULUM: &str = r#"
<mujoco>
  <option timestep="0.001"/>
  <worldbody>
    <body name="bob" pos="0 0 1">
      <joint name="swing" type="hinge" axis="0 1 0"/>
      <geom type="sphere" size="0.05" pos="0.5 0 0" mass="1"/>
    </body>
    <body name="free" pos="0 0 2">
      <freejoint/>
      <geom type="sphere" size="0.05" mass="1"/>
    </body>
  </worldbody>
  <equality>
    <weld name="hold" body1="free"/>
  </equality>
</mujoco>
"#;

#[test]
fn the_compi_model_loads_with_the_expected_sizes() {
    let model = Model::from_xml_str(include_str!("../models/compi.xml")).unwrap();
    // Six hinges plus the ball's free joint (7 coordinates, 6 velocities).
    assert_eq!(model.nq(), 13);
    assert_eq!(model.nv(), 12);
    assert_eq!(model.nu(), 12);
    assert_eq!(model.neq(), 1);
    assert_eq!(model.timestep(), 0.001);
    assert!(model.integrator_is_euler());
}

#[test]
fn the_model_file_loads_from_its_path() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/compi.xml");
    let model = Model::from_xml_file(&path).unwrap();
    assert_eq!(model.nq(), 13);
}

#[test]
fn a_bad_xml_gives_the_loaders_error_text() {
    let err = Model::from_xml_str("<mujoco><worldbody><bogus/></worldbody></mujoco>").unwrap_err();
    match err {
        MujocoError::Load(text) => assert!(text.contains("bogus"), "{text}"),
        other => panic!("expected a load error, got {other:?}"),
    }
    let err = Model::from_xml_str("<mujoco><worldbody>").unwrap_err();
    assert!(
        matches!(err, MujocoError::Load(ref t) if !t.is_empty()),
        "{err:?}"
    );
}

#[test]
fn a_missing_file_gives_the_loaders_error_text() {
    let err = Model::from_xml_file(Path::new("no/such/model.xml")).unwrap_err();
    match err {
        MujocoError::Load(text) => assert!(text.contains("model.xml"), "{text}"),
        other => panic!("expected a load error, got {other:?}"),
    }
}

#[test]
fn names_resolve_to_indices_and_unknown_names_to_none() {
    let model = Model::from_xml_str(PENDULUM).unwrap();
    assert_eq!(model.body("bob"), Some(1));
    assert_eq!(model.joint("swing"), Some(0));
    assert_eq!(model.equality("hold"), Some(0));
    assert_eq!(model.body("nobody"), None);
    assert_eq!(model.body("nul\0inside"), None);
    assert_eq!(model.joint_qpos_address(1), Ok(1));
    assert_eq!(model.joint_dof_address(1), Ok(1));
    assert!(matches!(
        model.joint_qpos_address(2),
        Err(MujocoError::NoSuchElement { .. })
    ));
}

#[test]
fn data_refuses_a_model_it_was_not_made_for() {
    let a = Model::from_xml_str(PENDULUM).unwrap();
    let b = a.try_clone().unwrap();
    let mut data = Data::new(&a).unwrap();
    assert_eq!(data.step(&b), Err(MujocoError::ModelMismatch));
    assert_eq!(data.reset(&b), Err(MujocoError::ModelMismatch));
    assert_eq!(data.time(), 0.0);
    assert_eq!(data.step(&a), Ok(()));
    assert_eq!(data.time(), 0.001);
}

#[test]
fn stepping_integrates_gravity_and_reset_returns_to_the_reference_pose() {
    let mut model = Model::from_xml_str(PENDULUM).unwrap();
    let hold = model.equality("hold").unwrap();
    model.set_eq_active(hold, false).unwrap();
    let mut data = Data::new(&model).unwrap();
    for _ in 0..100 {
        data.step(&model).unwrap();
    }
    // Semi-implicit Euler: after n steps v = −g n dt, z drop = g dt² n(n+1)/2.
    let free_z = data.qpos()[3];
    let expected = 2.0 - 9.81 * 0.001 * 0.001 * 100.0 * 101.0 / 2.0;
    assert!((free_z - expected).abs() < 1e-9, "{free_z} vs {expected}");
    assert!(data.qpos()[0].abs() > 1e-3, "the pendulum swings");
    data.reset(&model).unwrap();
    assert_eq!(data.qpos()[3], 2.0);
    assert_eq!(data.time(), 0.0);
}

#[test]
fn eq_active_lives_in_the_model_so_reset_keeps_it_and_copies_are_independent() {
    let mut model = Model::from_xml_str(PENDULUM).unwrap();
    let hold = model.equality("hold").unwrap();
    let copy = model.try_clone().unwrap();
    assert_eq!(model.eq_active(hold), Ok(true));
    model.set_eq_active(hold, false).unwrap();
    let mut data = Data::new(&model).unwrap();
    data.reset(&model).unwrap();
    assert_eq!(model.eq_active(hold), Ok(false));
    assert_eq!(copy.eq_active(hold), Ok(true));
    assert!(model.set_eq_active(1, true).is_err());
}

#[test]
fn the_weld_holds_a_body_and_releasing_it_lets_it_fall() {
    let mut model = Model::from_xml_str(PENDULUM).unwrap();
    let hold = model.equality("hold").unwrap();
    let mut data = Data::new(&model).unwrap();
    for _ in 0..200 {
        data.step(&model).unwrap();
    }
    // Held by a soft constraint: it sags by millimetres, no more.
    assert!((data.qpos()[3] - 2.0).abs() < 0.01);
    model.set_eq_active(hold, false).unwrap();
    for _ in 0..200 {
        data.step(&model).unwrap();
    }
    assert!(data.qpos()[3] < 1.85);
}

#[test]
fn a_simulation_that_blows_up_reports_a_warning() {
    // A huge velocity gain under explicit Euler diverges within steps.
    let xml = PENDULUM.replace(
        "</mujoco>",
        r#"<actuator><velocity joint="swing" kv="1e9"/></actuator></mujoco>"#,
    );
    let model = Model::from_xml_str(&xml).unwrap();
    let mut data = Data::new(&model).unwrap();
    data.qvel_mut()[0] = 1.0;
    let mut result = Ok(());
    for _ in 0..1000 {
        result = data.step(&model);
        if result.is_err() {
            break;
        }
    }
    assert!(
        matches!(result, Err(MujocoError::Unstable { .. })),
        "{result:?}"
    );
    assert!(data.warning().is_some());
    data.reset(&model).unwrap();
    assert_eq!(data.warning(), None);
}

#[test]
fn models_and_data_can_move_to_other_threads() {
    fn is_send<T: Send>() {}
    is_send::<Model>();
    is_send::<Data>();
    let model = Model::from_xml_str(PENDULUM).unwrap();
    let handle = std::thread::spawn(move || {
        let mut data = Data::new(&model).unwrap();
        data.step(&model).unwrap();
        data.time()
    });
    assert_eq!(handle.join().unwrap(), 0.001);
}
