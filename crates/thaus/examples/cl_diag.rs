//! Diagnosis of S5-CL collisions: per-step planner outcome and violations against the
//! true separation at the next step. `cargo run --release -p thaus --example cl_diag --
//! [RUNS] [CONTROLLER] [SCENARIO]`.

use thaus::sim::campaign::episode_seed;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let runs: u64 = args.get(1).map_or(Ok(20), |s| s.parse())?;
    let name = args.get(2).map_or("pclrhc", |s| s.as_str());
    let file = args
        .get(3)
        .map_or("data/scenarios/s5_closed_loop.toml", |s| s.as_str());
    let sc = thaus::scenario::load(file)?;
    let cl = sc.closed_loop()?.ok_or("no closed loop")?;
    let radius = cl.collision_radius();
    // [previous outcome] -> [steps without, with a collision at the next row, SCP iterations]
    let mut table = std::collections::BTreeMap::<String, [u64; 3]>::new();
    let mut iters = Vec::new();
    let mut qp_iters = 0u64;
    for k in 0..runs {
        let mut w = cl.world.clone();
        w.seed = episode_seed(2025, k);
        let mut c = cl.controller(Some(name))?;
        let t = thaus::sim::run(&w, c.as_mut())?;
        for i in 0..t.times.len() - 1 {
            let r = &t.robot[i + 1];
            let d = t.divers[0][i + 1].state.xy();
            let sep = ((r[0] - d[0]).powi(2) + (r[1] - d[1]).powi(2)).sqrt();
            let col = usize::from(sep < radius);
            let mut its = 0;
            let key = match t.planner[i] {
                Some(p) => {
                    iters.push(p.iterations);
                    qp_iters += u64::from(p.qp_iterations);
                    its = p.iterations as u64;
                    let kind = if p.collision_violation > 1e-6 {
                        "+col"
                    } else if p.linear_violation > 1e-6 {
                        "+wall"
                    } else {
                        ""
                    };
                    format!("{}{}", p.outcome.name(), kind)
                }
                None => "none".into(),
            };
            let e = table.entry(key).or_default();
            e[col] += 1;
            e[2] += its;
            if col == 1 && std::env::var_os("VERBOSE").is_some() {
                eprintln!("ep {k} row {i}: {:?} sep {sep:.3}", t.planner[i]);
            }
        }
    }
    let total: u64 = table.values().map(|v| v[0] + v[1]).sum();
    let cols: u64 = table.values().map(|v| v[1]).sum();
    println!(
        "steps {total} collisions {cols} rate {:.4}",
        cols as f64 / total as f64
    );
    let all_its: u64 = table.values().map(|v| v[2]).sum();
    for (k, v) in &table {
        let n = v[0] + v[1];
        println!(
            "{k:>20}: {n:6} steps ({:5.1}%), {:4} collisions, rate {:.4}, {:5.1} SCP iterations per step ({:4.1}% of all)",
            100.0 * n as f64 / total as f64,
            v[1],
            v[1] as f64 / n as f64,
            v[2] as f64 / n as f64,
            100.0 * v[2] as f64 / all_its.max(1) as f64
        );
    }
    iters.sort();
    let scp_iters = iters.iter().sum::<usize>();
    println!(
        "iterations median {} p90 {} mean {:.2}; interior-point iterations {} ({:.1} per SCP iteration)",
        iters[iters.len() / 2],
        iters[iters.len() * 9 / 10],
        scp_iters as f64 / iters.len() as f64,
        qp_iters,
        qp_iters as f64 / scp_iters.max(1) as f64
    );
    Ok(())
}
