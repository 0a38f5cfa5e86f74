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

/// The shared Metropolis chains the paper-scale runs draw their canonical starts from:
/// 200 starts per chain (800,000 and 24,000 are multiples: 4000 and 120 chains, the
/// statistical units), 100 sweeps apart. At 100 sweeps the starts' statistical inefficiency
/// for H(1) and int_0^1 Omega is 0.93 +- 0.17 and 1.00 +- 0.18 (tests/start_correlation.rs),
/// so each path is an effectively independent sample; a thinning of 10 would make the
/// start 10x cheaper but cost 2.4-3x more paths per independent sample, and a path
/// (1667-5000 steps) costs far more than 90 sweeps. The anneal (4000 sweeps) is amortised
/// over the chain: 120 sweeps per start instead of 4000.
///
/// The chains have their own seed, [`PAPER_CHAIN_SEED`], so the paper scenes that start
/// from the canonical ensemble of the same system (all four) draw the same positions for
/// sample i, each with its own momenta: `noneq reproduce` keeps the positions the first
/// scene computed ([`crate::ensemble::shared_chain::keep_starts`]) and the others take them
/// from there.
pub const PAPER_CHAIN: SharedChain = SharedChain {
    starts: 200,
    thinning: 100,
    seed: Some(PAPER_CHAIN_SEED),
};

/// The seed of [`PAPER_CHAIN`]'s chains: paper-fig1's scene seed, so fig1's starts are the
/// ones it drew before the chains had a seed of their own (the other scenes' changed).
pub const PAPER_CHAIN_SEED: u64 = 1;

/// How `--scale paper` runs one of the paper's scenes ([`paper_scale`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperScale {
    /// The paper's sample count (Sec. IV).
    pub samples: u64,
    /// The leapfrog step ([`PAPER_SCALE_DT`]; the scene files' is the paper's dt = 0.003).
    pub dt: f64,
    /// The output interval, where it differs from the scene file's.
    pub output_interval: Option<f64>,
    /// `integrator.information_stride`, where it differs from the scene file's.
    pub information_stride: Option<u64>,
}

/// The leapfrog step of a paper-scale run where the work-precision study lets it differ
/// from the paper's dt = 0.003: three times the paper's step, a third of the dynamics.
///
/// On the paper's four scenes (`noneq work-precision SCENE --dt 0.01,0.006 --integrators
/// leapfrog --reference leapfrog:0.003 --samples 64`) the leapfrog's error at dt = 0.01 is
/// second order in dt and a few percent of the paper-scale standard error of every recorded
/// estimate; tests/paper_scale.rs bounds that bias, paired over the same starts, below a
/// quarter of the paper-scale standard error of each gated quantity at every output time
/// (docs/scenes.md, "Choosing dt"). A contact still takes ~220 steps of it per collision
/// time pi/omega, and the network's linear stability ends near dt = 0.9. It is also the
/// largest step paper-fig5-t0's output interval (0.01, the grid of its TTCF trapezoids)
/// admits.
pub const PAPER_SCALE_DT: f64 = 0.01;

/// The output interval of paper-fig2 at the paper's scale: every other output time of the
/// scene file's 0.03, 84 points of t in (0, 5] instead of 167. A fig2 sample's cost is one
/// backward run of t0 per output time (I and its rate, docs/physics.md 3.7), so this halves
/// it. Every quantity fig2 records is a value at its time (int Omega = I(t) - I(0) - int
/// Lambda is not a quadrature over the output grid), so the kept points are the same numbers
/// up to the round-off of where the steps between output times end, amplified by the chaotic
/// dynamics (tests/paper_scale.rs: a bias bound of 1.8e-3 of the paper-scale standard error).
pub const PAPER_SCALE_FIG2_INTERVAL: f64 = 0.06;

/// How `--scale paper` runs a built-in scene (Sec. IV: 800,000 paths from equilibrium for
/// Figs 1, 3 and 5 at t0 = 0, 24,000 from the t0 = 1 start of Figs 2 and 4, 800,000 from the
/// t0 = 5 start of Fig 5), or `None` for a scene that is not one of the paper's (`noneq
/// reproduce --scale paper` keeps its default scale). The step is [`PAPER_SCALE_DT`] for all
/// four:
/// - paper-fig2's backward runs of I then take the preparation's own lattice (stride 1, 100
///   steps of 0.01 per output time), not the scene file's stride 3 of dt = 0.003 (111 steps
///   of 0.009): against the exact information at dt = 0.003 its bias is the smaller of the
///   two (tests/paper_scale.rs), and a sample costs 0.78 of one at stride 3. Its output
///   interval is [`PAPER_SCALE_FIG2_INTERVAL`];
/// - paper-fig5-t0's exact Lees-Edwards estimate (`stress_xy_ttcf_le`) carries a one-sided
///   strain difference at eps = 1e-6 whose contact-event noise (jump / eps with probability
///   ~eps) differs between two steps, so its bias is bounded at the companion tilts 1e-3 and
///   1e-2 (`output.strain_response_tilt`), where that noise is small, and carried to 1e-6 by
///   the mean's linear dependence on the tilt (tests/paper_scale.rs: 0.049 of the paper-scale
///   standard error). The noise itself widens X_LE's per-sample spread by 2e-4 at dt = 0.01
///   (1.4961e-2 against 1.4958e-2 at 0.003, the same 400 starts of the chains before
///   `PAPER_CHAIN_SEED`). Its output grid, on which its TTCF integrals are trapezoids, stays.
pub fn paper_scale_of(name: &str) -> Option<PaperScale> {
    let (samples, output_interval, information_stride) = match name {
        "paper-fig1" | "paper-fig5-t0" | "paper-fig5-t5" => (800_000, None, None),
        "paper-fig2" => (24_000, Some(PAPER_SCALE_FIG2_INTERVAL), Some(1)),
        _ => return None,
    };
    Some(PaperScale {
        samples,
        dt: PAPER_SCALE_DT,
        output_interval,
        information_stride,
    })
}

/// The sample count of the paper's ensemble a built-in scene reproduces ([`paper_scale_of`]).
pub fn paper_samples(name: &str) -> Option<u64> {
    paper_scale_of(name).map(|p| p.samples)
}

/// A built-in scene at the paper's scale ([`paper_scale_of`]): the paper's sample count, its
/// canonical starts from [`PAPER_CHAIN`], its step, and the output interval and information
/// stride where those differ from the scene file's; a scene that is not one of the paper's
/// is left as it is.
pub fn paper_scale(scene: &mut Scene) {
    let Some(paper) = paper_scale_of(&scene.name) else {
        return;
    };
    scene.samples = paper.samples;
    scene.integrator.dt = paper.dt;
    if let Some(interval) = paper.output_interval {
        scene.output.interval = interval;
    }
    if let Some(stride) = paper.information_stride {
        scene.integrator.information_stride = Some(stride);
    }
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
