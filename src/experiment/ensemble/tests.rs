use super::{EnsembleRun, EnsembleSpec, FactorKind, Method, samples_header};
use crate::scene::Scene;
use std::path::Path;

fn spec(text: &str) -> EnsembleSpec {
    ron::from_str(text).unwrap()
}

fn run_of(s: EnsembleSpec, method: Method) -> EnsembleRun {
    let varied = (0..s.factors.len()).collect();
    EnsembleRun {
        spec: s,
        base: Scene::paper(),
        method,
        varied,
        shard: (0, 1),
    }
}

const TWO: &str = r#"(
    controllers: [hybrid],
    trials: 1,
    factors: [
        (field: "sim.friction", dist: Uniform(0.3, 0.9), kind: Robot, source: "a table"),
        (field: "gait.shape", dist: Choice(["Woven", "Paper"]), kind: Ours, source: "ours"),
    ],
)"#;

#[test]
fn a_spec_reads_and_its_sets_are_scenes() {
    let r = run_of(spec(TWO), Method::Morris { n: 2, levels: 4 });
    assert!(r.check("t.ron").is_ok());
    let rows = r.rows();
    assert_eq!(rows.len(), 2 * 3);
    let s = r.scene(&[1.0, 1.0]).unwrap();
    assert!((s.sim.friction - 0.9).abs() < 1e-12);
    assert_eq!(format!("{:?}", s.gait.shape), "Paper");
    // Every controller up and down, the same seeds in every set.
    assert_eq!(r.trials(&s).len(), 2);
    assert_eq!(
        samples_header(&r),
        "set,sim.friction,gait.shape,hybrid_success,hybrid_travel,hybrid_load_nm,hybrid_overload,hybrid_speed_mps,hybrid_angle_error_rad,hybrid_joints_angle_error_rad,hybrid_chatter_nm"
    );
}

#[test]
fn a_run_that_cannot_mean_anything_is_refused() {
    let bad = |text: &str, method: Method, says: &str| {
        let e = run_of(spec(text), method)
            .check("t.ron")
            .unwrap_err()
            .to_string();
        assert!(e.contains(says), "{says}: {e}");
    };
    let m = Method::Morris { n: 4, levels: 4 };
    let one = |f: &str, d: &str| {
        format!("(factors: [(field: \"{f}\", dist: {d}, kind: Robot, source: \"\")])")
    };
    let friction = one("sim.friction", "Uniform(0.3, 0.9)");
    let unread = "(controllers: [position], factors: [(field: \"controller.ratio_r\", dist: Uniform(0.0, 1.0), kind: Ours, source: \"\")])";
    for (text, method, says) in [
        (one("sim.nope", "Uniform(0.1, 0.2)"), m, "nope"),
        (
            one("sim.friction", "Uniform(0.5, 0.5)"),
            m,
            "empty or inverted",
        ),
        (
            one("sim.friction", "Uniform(0.9, 0.5)"),
            m,
            "empty or inverted",
        ),
        (
            one("sim.gear_stiffness_nm_per_rad", "LogUniform(0.0, 10.0)"),
            m,
            "above 0",
        ),
        (one("sim.friction", "Uniform(0.1, 50.0)"), m, "sim.friction"),
        (unread.to_string(), m, "none of the controllers reads"),
        (
            friction.clone(),
            Method::Morris { n: 1, levels: 4 },
            "at least 2 trajectories",
        ),
        (
            friction.clone(),
            Method::Morris { n: 4, levels: 3 },
            "even number",
        ),
        (friction, Method::Sobol { n: 4 }, "at least 8 base rows"),
    ] {
        bad(&text, method, says);
    }
    let twice = r#"(factors: [
        (field: "sim.friction", dist: Uniform(0.3, 0.9), kind: Robot, source: ""),
        (field: "sim.friction", dist: Uniform(0.3, 0.9), kind: Robot, source: ""),
    ])"#;
    bad(twice, m, "given twice");
    // Unknown spec fields are refused by the reader itself.
    assert!(ron::from_str::<EnsembleSpec>("(factors: [], trails: 2)").is_err());
}

#[test]
fn the_shipped_spec_is_valid() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/ensembles/paper.ron");
    let (s, base) = EnsembleSpec::load(Path::new(path)).unwrap();
    let varied = (0..s.factors.len()).collect();
    let r = EnsembleRun {
        spec: s,
        base,
        method: Method::Morris { n: 2, levels: 4 },
        varied,
        shard: (0, 1),
    };
    r.check(path).unwrap();
    assert!(r.spec.factors.len() >= 15, "{}", r.spec.factors.len());
    assert!(r.spec.factors.iter().all(|f| !f.source.trim().is_empty()));
    assert!(r.spec.factors.iter().any(|f| f.kind == FactorKind::Ours));
    // Every set of a design is a valid scene.
    for row in r.rows() {
        r.scene(&row).unwrap();
    }
}
