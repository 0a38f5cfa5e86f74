//! The built-in scenes (the JSON files under `scenes/`, compiled into the binary).

use crate::ensemble::granular::SharedChain;
use crate::error::SceneError;
use crate::scene::{PreparationSpec, Scene};

/// (name, JSON text) of every built-in scene.
pub const BUILTIN: &[(&str, &str)] = &[
    ("paper-fig1", include_str!("../scenes/paper-fig1.json")),
    ("paper-fig2", include_str!("../scenes/paper-fig2.json")),
    (
        "paper-fig5-t0",
        include_str!("../scenes/paper-fig5-t0.json"),
    ),
    (
        "paper-fig5-t5",
        include_str!("../scenes/paper-fig5-t5.json"),
    ),
    (
        "paper-velocity-rescaling",
        include_str!("../scenes/paper-velocity-rescaling.json"),
    ),
    (
        "elastic-spheres",
        include_str!("../scenes/elastic-spheres.json"),
    ),
    (
        "damped-oscillator",
        include_str!("../scenes/damped-oscillator.json"),
    ),
    (
        "damped-oscillator-nonequilibrium",
        include_str!("../scenes/damped-oscillator-nonequilibrium.json"),
    ),
    (
        "cubic-friction",
        include_str!("../scenes/cubic-friction.json"),
    ),
    (
        "stiffness-ramp",
        include_str!("../scenes/stiffness-ramp.json"),
    ),
    (
        "stiffness-ramp-crooks",
        include_str!("../scenes/stiffness-ramp-crooks.json"),
    ),
    (
        "dissipative-spheres",
        include_str!("../scenes/dissipative-spheres.json"),
    ),
    (
        "granular-stiffness-ramp",
        include_str!("../scenes/granular-stiffness-ramp.json"),
    ),
];

/// The sample count of the paper's ensemble a built-in scene reproduces (Sec. IV: 800,000
/// paths from equilibrium for Figs 1, 3 and 5 at t0 = 0, 24,000 from the t0 = 1 start of
/// Figs 2 and 4, 800,000 from the t0 = 5 start of Fig 5), or `None` for a scene that is not
/// one of the paper's (`noneq reproduce --scale paper` keeps its default scale).
pub fn paper_samples(name: &str) -> Option<u64> {
    match name {
        "paper-fig1" | "paper-fig5-t0" | "paper-fig5-t5" => Some(800_000),
        "paper-fig2" => Some(24_000),
        _ => None,
    }
}

/// The shared Metropolis chains the paper-scale runs draw their canonical starts from:
/// 200 starts per chain (800,000 and 24,000 are multiples: 4000 and 120 chains, the
/// statistical units), 100 sweeps apart. At 100 sweeps the starts' statistical inefficiency
/// for H(1) and int_0^1 Omega is 0.93 +- 0.17 and 1.00 +- 0.18 (tests/start_correlation.rs),
/// so each path is an effectively independent sample; a thinning of 10 would make the
/// start 10x cheaper but cost 2.4-3x more paths per independent sample, and a path
/// (1667-5000 steps) costs far more than 90 sweeps. The anneal (4000 sweeps) is amortised
/// over the chain: 120 sweeps per start instead of 4000.
pub const PAPER_CHAIN: SharedChain = SharedChain {
    starts: 200,
    thinning: 100,
};

/// A built-in scene at the paper's scale: the paper's sample count ([`paper_samples`]) with
/// its canonical starts from [`PAPER_CHAIN`]; a scene that is not one of the paper's is
/// left as it is.
pub fn paper_scale(scene: &mut Scene) {
    let Some(samples) = paper_samples(&scene.name) else {
        return;
    };
    scene.samples = samples;
    if let PreparationSpec::Metropolis(m) = &mut scene.start.preparation {
        m.chain = Some(PAPER_CHAIN);
    }
}

/// Every built-in scene, parsed.
pub fn builtin() -> Vec<Scene> {
    BUILTIN
        .iter()
        .map(|(name, text)| {
            Scene::from_json(text)
                .unwrap_or_else(|e| panic!("built-in scene {name} is invalid: {e}"))
        })
        .collect()
}

/// A built-in scene by name (scene files are read by the command line, which hands their
/// text to [`Scene::from_json`]).
///
/// # Errors
/// An unknown name, with a pointer to `noneq scenes`.
pub fn load(name: &str) -> Result<Scene, SceneError> {
    let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name) else {
        return Err(SceneError::new(
            "scene",
            format!("`{name}` is neither a built-in scene (see `noneq scenes`) nor a file"),
        ));
    };
    Scene::from_json(text)
}
