//! A fourth robot from outside the crate: a one-DOF pneumatic crawler ([`model`]) that gets
//! every `sorofit` command (check, fit, simulate, optimise, synth, all, models) by implementing
//! [`sorofit::robot::Robot`] ([`robot`]) and running sorofit's command line on the built-in
//! registry with it added. README, "Adding your robot", walks through it;
//! `examples/crawler/datasets/README.md` says where its data come from.
//!
//! ```text
//! cargo run --release --example crawler -- models
//! cargo run --release --example crawler -- all --fits examples/crawler/fits --reports examples/crawler/reports
//! ```

mod figures;
mod fit;
mod model;
mod report;
mod robot;

/// The whole `sorofit` command line, with the crawler registered beside the built-in robots.
fn main() -> std::process::ExitCode {
    sorofit::cli::main(registry())
}

/// The built-in robots and the crawler.
fn registry() -> sorofit::robot::Registry {
    sorofit::robots::registry().with(&robot::Crawler)
}

#[cfg(test)]
mod tests {
    use super::*;
    use robot::Crawler;
    use sorofit::optimise::shard::Design;
    use sorofit::robot::Robot;

    #[test]
    fn the_registry_has_four_robots_and_lists_the_crawler_last() {
        let r = registry();
        assert_eq!(r.names(), ["inchworm", "snake", "rolling", "crawler"]);
        let p = r.defaults("crawler").unwrap();
        let names: Vec<&str> = p.iter().map(|p| p.name).collect();
        assert_eq!(
            names,
            [
                "k",
                "rest_span",
                "gain",
                "tau",
                "mu_front",
                "mu_hind",
                "mass"
            ]
        );
        // `simulate --duration` is shared with the inchworm: same kind and unit, or the CLI
        // refuses to start.
        sorofit::cli::simulate_flags(&r).unwrap();
    }

    /// The truth of the test campaign, away from the defaults the fit starts from.
    fn truth() -> sorofit::params::ParamSet {
        let mut p = registry().defaults("crawler").unwrap();
        for (k, v) in [
            ("k", 320.0),
            ("gain", 0.27),
            ("tau", 0.22),
            ("mu_front", 0.25),
        ] {
            p.set_display(k, v).unwrap();
        }
        p
    }

    #[test]
    fn the_fit_recovers_the_truth_of_a_synthetic_campaign() {
        let d = tempfile::tempdir().unwrap();
        let truth = truth();
        robot::Crawler.synth(&truth, 3, d.path()).unwrap();
        let exp_path = d.path().join("crawler.toml");
        std::fs::write(
            &exp_path,
            "name = \"crawler\"\nmodel = \"crawler\"\n\
             [[data]]\nkind = \"force-span\"\npath = \"force_span.csv\"\n\
             [[data]]\nkind = \"speed-sweep\"\npath = \"speed_sweep.csv\"\n\
             [params]\nk = { value = 200.0, min = 10.0, max = 2000.0 }\n\
             rest_span = { value = 50.0, min = 10.0, max = 200.0 }\n\
             gain = { value = 0.2, min = 0.01, max = 2.0 }\n\
             tau = { value = 0.3, min = 0.01, max = 2.0 }\n\
             mu_front = { value = 0.3, min = 0.0, max = 2.0 }\n\
             mu_hind = { value = 0.4, vary = false }\n\
             mass = { value = 100.0, vary = false }\n",
        )
        .unwrap();
        let r = registry();
        let (exp, robot) = r.read_experiment(&exp_path).unwrap();
        let fitted = robot.fit(&exp, &|_| {}).unwrap();
        let result = fitted.result();
        assert!(result.converged, "{}", result.termination);
        for name in ["k", "rest_span", "gain", "tau", "mu_front"] {
            // Within three standard errors (a 95 % interval misses one parameter in twenty by
            // design), and with errors small enough for the check to mean something.
            let p = result.param(name).unwrap();
            let se = p.stderr.unwrap();
            let want = truth.param(name).unwrap().display_value();
            assert!(
                (p.value - want).abs() <= 3.0 * se,
                "{name}: truth {want}, fitted {} ± {se}",
                p.value
            );
            assert!(se < 0.15 * want.abs(), "{name}: ± {se}");
        }
        fitted.report(&d.path().join("report")).unwrap();
        assert!(d.path().join("report/summary.json").is_file());
    }

    #[test]
    fn problems_are_checked_with_the_crawlers_limits() {
        let d = tempfile::tempdir().unwrap();
        let read = |limits: &str| {
            let p = d.path().join("p.toml");
            std::fs::write(
                &p,
                format!("name = \"x\"\nmodel = \"crawler\"\n[limits]\n{limits}"),
            )
            .unwrap();
            registry().read_problem(&p).map(|_| ())
        };
        read("pressure_max = 60.0\nfrequency = [0.2, 3.0]\n").unwrap();
        let e = read("voltage_max = 9.0\n").unwrap_err().to_string();
        assert!(
            e.contains("limits.voltage_max") && e.contains("unknown limit"),
            "{e}"
        );
        let e = read("frequency = [3.0, 1.0]\n").unwrap_err().to_string();
        assert!(e.contains("limits.frequency"), "{e}");
        let e = read("pressure_min = 80.0\n").unwrap_err().to_string();
        assert!(e.contains("limits.pressure_min"), "{e}");
    }

    #[test]
    fn the_fastest_drive_is_at_the_pressure_limit_and_inside_the_frequencies() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("p.toml");
        std::fs::write(
            &p,
            "name = \"x\"\nmodel = \"crawler\"\n[limits]\npressure_max = 60.0\n",
        )
        .unwrap();
        let (problem, _) = registry().read_problem(&p).unwrap();
        // The two stages `sorofit optimise` runs: the whole grid, then the refinement.
        let all: Vec<usize> = (0..Crawler.design_size(&problem).unwrap()).collect();
        let points = Crawler.evaluate_design(&problem, &all, &|_| {}).unwrap();
        let design = Design {
            points,
            elapsed_s: 0.0,
        };
        let (opt, _) = robot::optimise_from(&problem, &design, &|_| {}).unwrap();
        assert!(
            (opt.schedule.pressure.value - 60.0).abs() < 1e-3,
            "{:?}",
            opt.schedule
        );
        let f = opt.schedule.frequency.value;
        // No grid point beats the answer (the refinement only improves on the grid).
        let c = model::Crawler::from_params(&problem.params).unwrap();
        for i in 1..=48 {
            let g = 0.2 + 0.1 * f64::from(i - 1);
            if g > opt.quasi_static_max_hz {
                break;
            }
            let v = c.steady_speed(&model::Drive::new(60e3, g, 0.5).unwrap()) * 1e3;
            assert!(v <= opt.predicted.speed.value + 1e-9, "{g} Hz: {v}");
        }
        assert!(f > 0.2 && f < opt.quasi_static_max_hz, "{f}");
    }
}
