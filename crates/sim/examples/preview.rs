//! Renders both cameras of a scenario at a few times to PNG files, with the
//! render times (thread CPU time):
//! `cargo run --release -p rovmap-sim --example preview -- SCENARIO.toml OUT_PREFIX|- T1 T2 ...`

use std::time::Instant;

/// CPU time of this thread, s (Linux), or wall time elsewhere.
fn cpu_s(wall: &Instant) -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map(|ns| ns * 1e-9)
        .unwrap_or_else(|| wall.elapsed().as_secs_f64())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(path), Some(prefix)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: preview SCENARIO.toml OUT_PREFIX|- [TIME_S ...]");
        std::process::exit(2);
    };
    let text = std::fs::read_to_string(path)?;
    let scenario = rovmap_sim::Scenario::from_toml(&text)?;
    let times: Vec<f64> = args[3..].iter().map(|t| t.parse()).collect::<Result<_, _>>()?;
    if let Some(n) = std::env::var("RENDER_THREADS").ok().and_then(|v| v.parse().ok()) {
        rovmap_sim::set_render_threads(n);
    }
    let wall = Instant::now();
    let t0 = cpu_s(&wall);
    let scene = rovmap_sim::Scene::new(&scenario)?;
    eprintln!("setup {:.3} s cpu", cpu_s(&wall) - t0);
    let (mut sum_o, mut sum_r) = (0.0, 0.0);
    let (mut min_o, mut min_r) = (f64::INFINITY, f64::INFINITY);
    for (k, &t) in times.iter().enumerate() {
        let a = cpu_s(&wall);
        let overhead = scene.render_overhead(t, k as u64);
        let b = cpu_s(&wall);
        let rov = scene.render_rov(t, k as u64);
        let c = cpu_s(&wall);
        sum_o += b - a;
        sum_r += c - b;
        min_o = min_o.min(b - a);
        min_r = min_r.min(c - b);
        let state = scene.trajectory().at(t);
        let p = state.position;
        eprintln!(
            "t={t:.1}: overhead {:.1} ms, rov {:.1} ms; rov at ({:.2}, {:.2}, {:.2}) yaw {:.0} deg tilt {:.0}",
            (b - a) * 1e3,
            (c - b) * 1e3,
            p.x,
            p.y,
            p.z,
            state.euler.z.to_degrees(),
            state.tilt_deg
        );
        for bx in &rov.boxes {
            eprintln!(
                "    {:?} #{} box {:?} visible {:.2} at {:.2} m",
                bx.class, bx.id, bx.bbox_px, bx.visible_fraction, bx.distance_m
            );
        }
        if prefix != "-" {
            // The ROV image with its ground-truth boxes drawn.
            let mut boxed = rov.image.clone();
            for bx in &rov.boxes {
                let color = [[255u8, 0, 0], [0, 255, 0], [255, 255, 255], [255, 0, 255]][bx.class.index()];
                let [x0, y0, x1, y1] = bx.bbox_px;
                for x in x0..x1 {
                    for y in [y0, y1.saturating_sub(1)] {
                        let k = (y * boxed.width + x) as usize * 3;
                        boxed.data[k..k + 3].copy_from_slice(&color);
                    }
                }
                for y in y0..y1 {
                    for x in [x0, x1.saturating_sub(1)] {
                        let k = (y * boxed.width + x) as usize * 3;
                        boxed.data[k..k + 3].copy_from_slice(&color);
                    }
                }
            }
            for (name, img) in [("overhead", &overhead), ("rov", &rov.image), ("rov_boxes", &boxed)] {
                let file = format!("{prefix}_{name}_{t:05.1}.png");
                image::save_buffer(&file, &img.data, img.width, img.height, image::ExtendedColorType::Rgb8)?;
                eprintln!("    {file}");
            }
        }
    }
    if !times.is_empty() {
        let n = times.len() as f64;
        eprintln!(
            "mean: overhead {:.1} ms, rov {:.1} ms; fastest: overhead {:.1} ms, rov {:.1} ms",
            sum_o / n * 1e3,
            sum_r / n * 1e3,
            min_o * 1e3,
            min_r * 1e3
        );
    }
    Ok(())
}
