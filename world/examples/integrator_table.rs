//! Prints the integration-error table of the foundations issue:
//! `cargo run --release -p world --example integrator_table`.
use model::ode::Method;
use world::accuracy::{errors_against, two_satellite_run_with};

fn main() {
    let s = msgs::Scenario::from_toml_str("name = \"acc\"\n", "default", &[]).unwrap();
    for same in [false, true] {
        println!(
            "== sails: {} ==",
            if same {
                "same attitude (θ = 0.1)"
            } else {
                "different attitudes (θ = 0.1 / θ = 0.2, φ = 1)"
            }
        );
        let reference = two_satellite_run_with(&s, Method::Dp5, 1.0, same);
        let finer = two_satellite_run_with(&s, Method::Dp5, 0.5, same);
        println!(
            "reference DP5 1 s vs 0.5 s: {:?}",
            errors_against(&reference, &finer)
        );
        println!("| method | substep s | f-evals per 60 s | absolute m | relative m |");
        println!("|---|---|---|---|---|");
        for (m, h) in [
            (Method::Rk4, 60.0),
            (Method::Rk4, 30.0),
            (Method::Rk4, 10.0),
            (Method::Rk4, 5.0),
            (Method::Dp5, 60.0),
            (Method::Dp5, 30.0),
            (Method::Dp5, 20.0),
            (Method::Dp5, 15.0),
            (Method::Dp5, 12.0),
            (Method::Dp5, 10.0),
        ] {
            let e = errors_against(&reference, &two_satellite_run_with(&s, m, h, same));
            println!(
                "| {m:?} | {h} | {} | {:.4} | {:.5} |",
                m.stages() * (60.0 / h) as usize,
                e.absolute_m,
                e.relative_m
            );
        }
    }
}
