//! Designs RCHP for a rig file and prints the design's numbers:
//! `cargo run --release -p marths-rig --example design -- data/rigs/three.toml [design.json]`.

use std::path::PathBuf;

fn main() {
    let Some(path) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: design RIG.toml");
        std::process::exit(2);
    };
    let rig = match marths_rig::Rig::from_file(&path) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    for note in &rig.notes {
        println!("note: {note}");
    }
    let d = match rig.design() {
        Ok(d) => d,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    println!(
        "{}: {} actuators, {} plant states, weights {}",
        rig.name,
        rig.actuators,
        rig.plant.nstates(),
        match rig.crossover_multiple {
            None => "from the file".to_string(),
            Some(k) => format!("by the default rule, crossover {k:.3} x the actuators' bandwidths"),
        }
    );
    if let Some(out) = std::env::args_os().nth(2) {
        let json = serde_json::to_string_pretty(&d.to_json(&rig)).expect("JSON");
        if let Err(e) = std::fs::write(&out, json) {
            eprintln!("error: {}: {e}", PathBuf::from(out).display());
            std::process::exit(1);
        }
    }
    println!("gamma_min {:.6}, gamma {:.6}", d.gamma_min, d.gamma);
    println!("closed-loop abscissa {:.3} 1/s", d.closed_loop_abscissa);
    for i in 0..rig.actuators {
        let w = &rig.spec.weights.w1[i];
        println!(
            "actuator {}: delay {:.3} ms, eta {:.3}, settling {}, interaction {:.4}, W1 = ({:.4} s + {:.4})/(s + {})",
            i + 1,
            d.delay[i] * 1e3,
            d.eta[i],
            d.settling[i].map_or("-".into(), |t| format!("{:.4} s", t)),
            d.interaction[i],
            w[0],
            w[1],
            w[2]
        );
    }
}
