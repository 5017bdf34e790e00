use super::*;

fn load(text: &str) -> LaunchFile {
    LaunchFile::parse(text, "t.launch", &[], &mut |_| None).expect("loads")
}

fn param<'a>(launch: &'a LaunchFile, name: &str) -> &'a Value {
    &launch.params.iter().find(|(k, _)| k == name).unwrap_or_else(|| panic!("no {name} in {:?}", launch.params)).1
}

#[test]
fn upstream_husky_test_file_gives_the_filter_node_its_private_parameters_and_the_test_its_figures() {
    let text = include_str!("../../../../../fixtures/robot_localization/husky_bag1_ekf.test");
    let launch = load(text);
    let names: Vec<(&str, NodeElement)> = launch.nodes.iter().map(|n| (n.name.as_str(), n.element)).collect();
    assert_eq!(
        names,
        [
            ("/bl_imu", NodeElement::Node),
            ("/rosbagplay", NodeElement::Node),
            ("/test_ekf_localization_node_bag1_ekf", NodeElement::Node),
            ("/test_ekf_localization_node_bag1_pose", NodeElement::Test),
        ]
    );
    let filter = &launch.nodes[2];
    assert_eq!((filter.pkg.as_str(), filter.executable.as_str()), ("robot_localization", "ekf_localization_node"));
    let private = launch.private_params(filter);
    let get = |k: &str| private.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
    assert_eq!(get("frequency"), Some(Value::from(30)));
    assert_eq!(get("sensor_timeout"), Some(Value::from(0.1)));
    assert_eq!(get("two_d_mode"), Some(Value::Bool(false)));
    assert_eq!(get("odom0"), Some(Value::String("/husky_velocity_controller/odom".into())));
    let Some(Value::Sequence(imu0)) = get("imu0_config") else { panic!("imu0_config is a list") };
    assert_eq!(imu0.len(), 15);
    assert_eq!(imu0[3], Value::Bool(true));
    let Some(Value::Sequence(q)) = get("process_noise_covariance") else { panic!("a list") };
    assert_eq!((q.len(), q[0].as_f64(), q[224].as_f64()), (225, Some(0.05), Some(0.015)));
    // The global parameter and the test's own.
    assert_eq!(param(&launch, "/use_sim_time"), &Value::Bool(true));
    assert_eq!(param(&launch, "/test_ekf_localization_node_bag1_pose/tolerance"), &Value::from(1.0452));
    assert_eq!(
        param(&launch, "/test_ekf_localization_node_bag1_pose/output_final_position"),
        &Value::Bool(false),
        "$(arg output_final_position) is the argument's default"
    );
    // The static transform: yaw -90 degrees, roll +90 degrees.
    let (statics, problems) = launch.static_transforms();
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(statics.len(), 1);
    let t = &statics[0].transform;
    assert_eq!((t.header.frame_id.as_str(), t.child_frame_id.as_str()), ("base_link", "imu_link"));
    let q = t.transform.rotation.to_na().expect("unit");
    let (roll, pitch, yaw) = q.euler_angles();
    use std::f64::consts::FRAC_PI_2;
    assert!((roll - FRAC_PI_2).abs() < 1e-9 && pitch.abs() < 1e-9 && (yaw + FRAC_PI_2).abs() < 1e-9);
    assert_eq!(t.transform.translation.y, -0.3);
    assert_eq!(statics[0].place, "t.launch:13");
}

#[test]
fn arguments_groups_and_conditions_apply_as_roslaunch_applies_them() {
    let launch = load(
        r#"<?xml version="1.0"?>
<!-- a comment first -->
<launch>
  <arg name="robot" default="rov1"/>
  <arg name="use_gps" default="false"/>
  <arg name="rate" value="20"/>
  <group ns="$(arg robot)">
    <node pkg="robot_localization" type="ekf_localization_node" name="ekf">
      <param name="frequency" value="$(arg rate)"/>
      <param name="gps_on" value="$(arg use_gps)" type="str"/>
      <param name="/global_flag" value="1" type="bool"/>
      <param name="~private_too" value="x"/>
      <param name="navsat0" value="gps/fix" if="$(arg use_gps)"/>
      <param name="imu0" value="imu/data" unless="$(arg use_gps)"/>
      <remap from="imu/data" to="/sensors/imu"/>
    </node>
  </group>
  <param name="top" value="1.5e-3"/>
  <param name="bare" value="1e-9"/>
</launch>"#,
    );
    assert!(LaunchFile::looks_like_launch("<?xml version=\"1.0\"?>\n<!-- c -->\n<launch/>"));
    assert!(!LaunchFile::looks_like_launch("ekf_filter_node:\n  ros__parameters: {}"));
    let node = &launch.nodes[0];
    assert_eq!(node.name, "/rov1/ekf");
    assert_eq!(node.namespace(), "/rov1");
    assert_eq!(param(&launch, "/rov1/ekf/frequency"), &Value::from(20));
    assert_eq!(param(&launch, "/rov1/ekf/gps_on"), &Value::String("false".into()));
    assert_eq!(param(&launch, "/global_flag"), &Value::Bool(true));
    assert_eq!(param(&launch, "/rov1/ekf/private_too"), &Value::String("x".into()));
    assert_eq!(param(&launch, "/rov1/ekf/imu0"), &Value::String("imu/data".into()));
    assert!(launch.params.iter().all(|(k, _)| k != "/rov1/ekf/navsat0"), "`if` false drops the element");
    // roslaunch's own guess: a float needs a `.`; `1e-9` stays a string (read leniently later).
    assert_eq!(param(&launch, "/top"), &Value::from(1.5e-3));
    assert_eq!(param(&launch, "/bare"), &Value::String("1e-9".into()));
    // Remapped in the node's namespace.
    assert_eq!(node.remapped("imu/data"), "/sensors/imu");
    assert_eq!(node.remapped("odom"), "/rov1/odom");
}

#[test]
fn rosparam_loads_lists_mappings_files_and_deletes() {
    let mut asked = Vec::new();
    let launch = LaunchFile::parse(
        r#"<launch>
  <arg name="cfg" default="base.yaml"/>
  <node pkg="robot_localization" type="ukf_localization_node" name="ukf" ns="nav">
    <rosparam command="load" file="$(find my_pkg)/config/$(arg cfg)"/>
    <rosparam param="odom0_config">[true, true, false,
      false, false, false, false, false, false, false, false, false, false, false, false]</rosparam>
    <rosparam subst_value="true">
      alpha: 0.001
      frame: $(arg cfg)
      nested: {a: 1, b: [1, 2]}
    </rosparam>
    <rosparam command="delete" param="to_drop"/>
  </node>
</launch>"#,
        "t.launch",
        &[],
        &mut |name| {
            asked.push(name.to_string());
            (name == "config/base.yaml").then(|| "frequency: 50\nto_drop: 1\n".to_string())
        },
    )
    .expect("loads");
    assert_eq!(asked, ["base.yaml", "config/base.yaml"], "the file's name first, then its path in the package");
    let node = &launch.nodes[0];
    assert_eq!(node.name, "/nav/ukf");
    let private = launch.private_params(node);
    let keys: Vec<&str> = private.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(keys, ["frequency", "odom0_config", "alpha", "frame", "nested/a", "nested/b"]);
    assert_eq!(private[3].1, Value::String("base.yaml".into()), "subst_value applies $(arg)");
}

#[test]
fn includes_are_read_with_their_arguments_and_a_missing_one_is_named() {
    let included = r#"<launch>
  <arg name="parent"/>
  <arg name="z" default="0.5"/>
  <node pkg="tf2_ros" type="static_transform_publisher" name="cam" args="0.1 0 $(arg z) 0 0 0 1 $(arg parent) camera"/>
  <node pkg="tf" type="static_transform_publisher" name="old" args="0 0 0 1.5707963 0 0 $(arg parent) sonar 100"/>
</launch>"#;
    let text = r#"<launch>
  <include file="$(find rov_description)/launch/tf.launch" ns="rov">
    <arg name="parent" value="base_link"/>
  </include>
  <include file="$(find elsewhere)/launch/absent.launch"/>
</launch>"#;
    let launch =
        LaunchFile::parse(text, "main.launch", &[], &mut |name| (name == "tf.launch").then(|| included.into()))
            .expect("loads");
    let names: Vec<&str> = launch.nodes.iter().map(|n| n.name.as_str()).collect();
    assert_eq!(names, ["/rov/cam", "/rov/old"]);
    assert_eq!(launch.nodes[0].place, "tf.launch:4");
    let (statics, problems) = launch.static_transforms();
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(statics[0].transform.transform.translation.z, 0.5);
    assert_eq!(statics[0].transform.header.frame_id, "base_link");
    let yaw = statics[1].transform.transform.rotation.to_na().unwrap().euler_angles().2;
    assert!((yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-6, "tf's form: yaw first, then a period");
    assert_eq!(launch.notes.len(), 1, "{:?}", launch.notes);
    assert!(
        launch.notes[0].contains("main.launch:5") && launch.notes[0].contains("absent.launch"),
        "{:?}",
        launch.notes
    );

    // A required argument not given is roslaunch's error, naming it and where.
    let err = LaunchFile::parse(included, "tf.launch", &[], &mut |_| None).unwrap_err();
    assert_eq!(
        err.to_string(),
        "tf.launch:4: argument `parent` is required (declared without a value or default) and was not given"
    );
    // Given on the command line, it loads.
    let given = LaunchFile::parse(included, "tf.launch", &[("parent".into(), "odom".into())], &mut |_| None);
    assert_eq!(given.expect("loads").static_transforms().0[0].transform.header.frame_id, "odom");
}

#[test]
fn static_transforms_in_every_form_and_bad_ones_named() {
    let launch = load(
        r#"<launch>
  <node pkg="tf2_ros" type="static_transform_publisher" name="q" args="1 2 3 0 0 0.7071068 0.7071068 a b"/>
  <node pkg="tf2_ros" exec="static_transform_publisher" name="ros2"
        args="--x 1 --yaw 0.5 --frame-id map --child-frame-id odom"/>
  <node pkg="tf2_ros" type="static_transform_publisher" name="short" args="1 2 a b"/>
  <node pkg="tf2_ros" type="static_transform_publisher" name="nan" args="nan 0 0 0 0 0 a b"/>
  <node pkg="tf2_ros" type="static_transform_publisher" name="zero" args="0 0 0 0 0 0 0 a b"/>
</launch>"#,
    );
    let (statics, problems) = launch.static_transforms();
    assert_eq!(statics.len(), 2);
    let yaw = |i: usize| statics[i].transform.transform.rotation.to_na().unwrap().euler_angles().2;
    assert!((yaw(0) - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
    assert!((yaw(1) - 0.5).abs() < 1e-12);
    assert_eq!(statics[1].transform.transform.translation.x, 1.0);
    assert_eq!(statics[1].transform.child_frame_id, "odom");
    assert_eq!(problems.len(), 3, "{problems:?}");
    assert!(problems[0].starts_with("/short (t.launch:5"), "{problems:?}");
    assert!(problems[1].contains("`nan` is not a finite number"), "{problems:?}");
    assert!(problems[2].contains("the quaternion is zero"), "{problems:?}");
}

#[test]
fn broken_files_are_errors_naming_the_file_and_line() {
    let err = LaunchFile::parse("<launch><node name='a'></launch>", "bad.launch", &[], &mut |_| None).unwrap_err();
    assert!(matches!(err, LaunchError::Xml { .. }) && err.to_string().starts_with("bad.launch: not well-formed XML"));
    let err = LaunchFile::parse("<robot/>", "urdf.xml", &[], &mut |_| None).unwrap_err();
    assert_eq!(err.to_string(), "urdf.xml: the root element is <robot>, not <launch>: not a roslaunch file");
    let err =
        LaunchFile::parse("<launch>\n<param name='x' value='y' type='int'/></launch>", "p.launch", &[], &mut |_| None)
            .unwrap_err();
    assert_eq!(err.to_string(), "p.launch:2: parameter `x`: `y` is not an integer");
    let err =
        LaunchFile::parse("<launch>\n\n<param name='x' value='$(arg nope)'/></launch>", "p.launch", &[], &mut |_| None)
            .unwrap_err();
    assert_eq!(err.to_string(), "p.launch:3: argument `nope` is not declared before its use");
    // A file that includes itself stops at the depth limit.
    let selfish = "<launch><include file='self.launch'/></launch>";
    let err = LaunchFile::parse(selfish, "self.launch", &[], &mut |_| Some(selfish.into())).unwrap_err();
    assert!(err.to_string().contains("includes nested deeper than 16"), "{err}");
    // Each level including the next twice (2^12 files): the number of files read stops it.
    let level = |n: u32| format!("<launch><include file='l{n}.launch'/><include file='l{n}.launch'/></launch>");
    let mut next = |name: &str| {
        let n: u32 = name.strip_prefix('l')?.strip_suffix(".launch")?.parse().ok()?;
        (n < 12).then(|| level(n + 1))
    };
    let err = LaunchFile::parse(&level(0), "l0.launch", &[], &mut next).unwrap_err();
    assert!(err.to_string().contains("more than 256 included and rosparam files"), "{err}");
    // What cannot be evaluated is kept and said.
    let launch =
        load("<launch><param name='h' value='$(env HOME)/x' /><param name='e' value=\"$(eval 1 + (2))\"/></launch>");
    assert_eq!(param(&launch, "/h"), &Value::String("/x".into()));
    assert_eq!(param(&launch, "/e"), &Value::String("$(eval 1 + (2))".into()));
    assert_eq!(launch.notes.len(), 2, "{:?}", launch.notes);
}
