//! The benchmark's two systems as SSP descriptions: the benchmark system (paper section 5) and
//! the tracking system of the paper's Table 1, with the instance names, connections and
//! parameters the rest of the benchmark layer relies on.

use crate::benchmark::mode::ControllerMode;
use crate::engine::fmu::Value;
use crate::engine::ssp::{Component, Connection, SystemDescription};
pub use marths_benchmark::DEFAULT_INTENSITY;

/// The controller mode the shipped systems are written with: RCHP.
pub const CONTROLLER_MODE: ControllerMode = ControllerMode::Rchp;

fn conn(a: &str, o: &str, b: &str, i: &str) -> Connection {
    Connection {
        start_element: a.into(),
        start_connector: o.into(),
        end_element: b.into(),
        end_connector: i.into(),
    }
}

/// A structure instance driven by `record` at the benchmark's intensity, [`DEFAULT_INTENSITY`].
fn structure(name: &str, reference: bool, record: &str) -> Component {
    Component {
        name: name.into(),
        source: "resources/marths_structure.fmu".into(),
        connectors: Vec::new(),
        parameters: vec![
            ("reference_model".into(), Value::Boolean(reference)),
            ("ground_motion".into(), Value::String(record.into())),
            ("ground_motion_scale".into(), Value::Real(DEFAULT_INTENSITY)),
        ],
        parameter_origins: Vec::new(),
    }
}

fn plant() -> Component {
    Component {
        name: "plant".into(),
        source: "resources/marths_plant.fmu".into(),
        connectors: Vec::new(),
        parameters: Vec::new(),
        parameter_origins: Vec::new(),
    }
}

/// The controller in [`CONTROLLER_MODE`].
fn controller() -> Component {
    Component {
        name: "controller".into(),
        source: "resources/marths_controller.fmu".into(),
        connectors: Vec::new(),
        parameters: vec![("mode".into(), Value::Integer(CONTROLLER_MODE.fmi_value()))],
        parameter_origins: Vec::new(),
    }
}

/// The loop shared by both systems: `target` provides x_target_1/2; measurement and command
/// close the loop between plant and controller.
fn control_loop(target: &str) -> Vec<Connection> {
    vec![
        conn(target, "x_target_1", "controller", "x_target_1"),
        conn(target, "x_target_2", "controller", "x_target_2"),
        conn("plant", "x_meas_1", "controller", "x_meas_1"),
        conn("plant", "x_meas_2", "controller", "x_meas_2"),
        conn("controller", "u_1", "plant", "u_1"),
        conn("controller", "u_2", "plant", "u_2"),
    ]
}

/// A system of the benchmark driven by `record`: it runs from 0 to the record's end (for a builtin
/// record; no stop time for a record file, which may change) at the benchmark's 1/1024 s.
fn system(
    name: &str,
    record: &str,
    components: Vec<Component>,
    connections: Vec<Connection>,
) -> SystemDescription {
    let mut sys = SystemDescription {
        name: name.into(),
        components,
        connections,
        start_time: 0.0,
        stop_time: marths_benchmark::Record::builtin(record).map(|r| r.end_time_s()),
        step_size: Some(marths_benchmark::DT_S),
    };
    add_connectors(&mut sys);
    sys
}

/// The benchmark system (paper section 5): structure "ns", plant, controller, and structure "ref"
/// as ground truth, coupled as in the benchmark's Simulink model.
pub fn benchmark_system(record: &str) -> SystemDescription {
    let mut connections = vec![
        conn("plant", "f_x", "ns", "f_x"),
        conn("plant", "m_j7", "ns", "m_j7"),
        conn("plant", "m_j6", "ns", "m_j6"),
    ];
    connections.extend(control_loop("ns"));
    system(
        "marths-benchmark",
        record,
        vec![
            structure("ns", false, record),
            plant(),
            controller(),
            structure("ref", true, record),
        ],
        connections,
    )
}

/// The tracking system of the paper's Table 1: the reference structure driven by a record provides
/// the prescribed target; controller and plant track it (no force feedback).
pub fn tracking_system(record: &str) -> SystemDescription {
    system(
        "marths-tracking",
        record,
        vec![structure("target", true, record), plant(), controller()],
        control_loop("target"),
    )
}

/// Declares on each component the connectors its connections use (SSP tools expect them).
pub(crate) fn add_connectors(sys: &mut SystemDescription) {
    for c in &sys.connections {
        for (el, name, kind) in [
            (&c.start_element, &c.start_connector, "output"),
            (&c.end_element, &c.end_connector, "input"),
        ] {
            let comp = sys
                .components
                .iter_mut()
                .find(|k| &k.name == el)
                .expect("known component");
            if !comp.connectors.iter().any(|(n, _, _)| n == name) {
                comp.connectors
                    .push((name.clone(), kind.into(), "Real".into()));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::ssp::{FmuPorts, container_json};
    use anyhow::{Result, bail};

    #[test]
    fn round_trip() {
        let sys = benchmark_system("el-centro");
        let xml = sys.to_xml().unwrap();
        let back = SystemDescription::parse(&xml, "test").unwrap();
        assert_eq!(back, sys);
    }

    #[test]
    fn writes_what_libcosim_ecos_and_pyssp_read() {
        let sys = benchmark_system("el-centro");
        assert_eq!(sys.stop_time, Some(41.18), "El Centro ends at 41.18 s");
        assert_eq!(sys.step_size, Some(marths_benchmark::DT_S));
        let xml = sys.to_xml().unwrap();
        // One parameter-set name for Ecos' --parameterSet, on every component that has parameters.
        let sets = xml.matches("<ssv:ParameterSet ").count();
        assert_eq!(sets, 3, "ns, controller, ref carry parameters");
        assert_eq!(xml.matches("name=\"default\"").count(), sets, "{xml}");
        for needle in [
            "xmlns:osp=\"http://opensimulationplatform.com/SSP/OSPAnnotations\"",
            "<ssd:DefaultExperiment startTime=\"0.0\" stopTime=\"41.18\">",
            "<ssc:Annotation type=\"com.opensimulationplatform\">",
            "<osp:Algorithm>",
            "<osp:FixedStepAlgorithm baseStepSize=\"0.0009765625\"/>",
        ] {
            assert!(xml.contains(needle), "no {needle} in\n{xml}");
        }
        // No connection without both elements (libcosim and Ecos reject those).
        for line in xml.lines().filter(|l| l.contains("<ssd:Connection ")) {
            assert!(
                line.contains("startElement=") && line.contains("endElement="),
                "{line}"
            );
        }
        let tracking = tracking_system("kobe");
        let kobe_end = marths_benchmark::Record::builtin("kobe")
            .unwrap()
            .end_time_s();
        assert_eq!(tracking.stop_time, Some(kobe_end));
        // A record file may change: no stop time is claimed for it.
        assert_eq!(benchmark_system("/tmp/my-record.csv").stop_time, None);
    }

    #[test]
    fn step_size_annotation_is_read_and_checked() {
        let xml = benchmark_system("el-centro").to_xml().unwrap();
        let back = SystemDescription::parse(&xml, "t.ssd").unwrap();
        assert_eq!(back.step_size, Some(marths_benchmark::DT_S));
        let bad = xml.replace("baseStepSize=\"0.0009765625\"", "baseStepSize=\"-1\"");
        let e = SystemDescription::parse(&bad, "t.ssd")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("baseStepSize") && e.contains("-1") && e.contains("t.ssd"),
            "{e}"
        );
        // Another vendor's annotation with the same element name is not the OSP step.
        let other = xml.replace(
            "type=\"com.opensimulationplatform\"",
            "type=\"org.example.tool\"",
        );
        assert_eq!(
            SystemDescription::parse(&other, "t.ssd").unwrap().step_size,
            None
        );
    }

    fn test_ports(file: &str) -> Result<FmuPorts> {
        let outs: &[(&str, &[&str])] = match file {
            "marths_structure.fmu" => &[
                ("x_target_1", &["f_x", "m_j7", "m_j6"]),
                ("x_target_2", &["f_x", "m_j7", "m_j6"]),
                ("x", &["f_x", "m_j7", "m_j6"]),
            ],
            "marths_plant.fmu" => &[
                ("x_meas_1", &[]),
                ("x_meas_2", &[]),
                ("f_x", &[]),
                ("m_j7", &[]),
                ("m_j6", &[]),
                ("v_1", &["u_1"]),
            ],
            "marths_controller.fmu" => &[
                ("u_1", &["x_target_1", "x_meas_1"]),
                ("u_2", &["x_target_2", "x_meas_2"]),
            ],
            other => bail!("unknown {other}"),
        };
        Ok(FmuPorts {
            real_outputs: outs
                .iter()
                .map(|(o, d)| (o.to_string(), d.iter().map(|s| s.to_string()).collect()))
                .collect(),
        })
    }

    #[test]
    fn container_description_lists_fmus_in_dependency_order() {
        let sys = benchmark_system("el-centro");
        let text = container_json(&sys, "benchmark-container.fmu", &test_ports).unwrap();
        let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
        // plant feeds ns (forces), ns and plant feed the controller; the command into the plant
        // only reaches v_1, which feeds nobody: no loop, plant first.
        assert_eq!(
            doc["fmu"],
            serde_json::json!(["plant.fmu", "ns.fmu", "controller.fmu", "ref.fmu"])
        );
        assert_eq!(doc["path"]["ref.fmu"], "marths_structure.fmu");
        assert_eq!(doc["step_size"], marths_benchmark::DT_S);
        assert_eq!(doc["link"].as_array().unwrap().len(), sys.connections.len());
        let outputs: Vec<String> = doc["output"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| o[2].as_str().unwrap().to_string())
            .collect();
        // Connected outputs are not exposed (the container names them so itself); the others are.
        assert!(
            outputs.contains(&"ns.x".to_string()) && outputs.contains(&"plant.v_1".to_string())
        );
        assert!(
            !outputs
                .iter()
                .any(|o| o == "plant.f_x" || o == "controller.u_1")
        );
        let starts = doc["start"].as_array().unwrap();
        assert!(starts.contains(&serde_json::json!(["ref.fmu", "reference_model", "true"])));
        assert!(starts.contains(&serde_json::json!(["ns.fmu", "ground_motion_scale", "0.4"])));
        assert!(starts.contains(&serde_json::json!(["controller.fmu", "mode", "2"])));
        let e = container_json(&sys, "x.fmu", &|f: &str| bail!("no ports for {f}")).unwrap_err();
        assert!(format!("{e:#}").contains("component 'ns'"), "{e:#}");
    }

    #[test]
    fn errors_name_the_problem() {
        let xml = benchmark_system("kobe").to_xml().unwrap();
        let bad = xml.replace("endElement=\"plant\"", "endElement=\"plnat\"");
        let e = SystemDescription::parse(&bad, "sys.ssd")
            .unwrap_err()
            .to_string();
        assert!(e.contains("plnat") && e.contains("sys.ssd"), "{e}");
        let e = SystemDescription::parse("<a><b></a>", "x.ssd")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.ssd") && e.contains("malformed"), "{e}");
        let e = SystemDescription::parse(
            &xml.replace("<ssv:Real value=\"0.4\"/>", "<ssv:Real value=\"zero\"/>"),
            "y.ssd",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("ground_motion_scale") && e.contains("zero"),
            "{e}"
        );
    }
}
