use mujoco_rs::prelude::*;

#[test]
fn loads_a_model() {
    let model = MjModel::from_xml_string(
        r#"<mujoco><worldbody><geom type="plane" size="1 1 1"/><body pos="0 0 1"><freejoint/><geom type="sphere" size="0.1"/></body></worldbody></mujoco>"#,
    )
    .unwrap();
    assert_eq!(model.nq(), 7);
}
