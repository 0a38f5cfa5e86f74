//! A new dissipative model through the public API: a particle in the double well
//! U(x) = a (x^2 - 1)^2 with a friction law of our own, f(p) = -gamma p / (1 + p^2)
//! (saturating drag; Lambda = df/dp = -gamma (1 - p^2) / (1 + p^2)^2). The friction is
//! bounded and Lipschitz, so the flow is onto and Z_t = Z_0: from a canonical start the IFT
//! (15) says Delta F = -ln <e^{-int Omega}> = 0, and S(t) = <int_0^t Omega> >= 0 (18)
//! (docs/physics.md 3.1, 3.3). Run: `cargo run --release --example double_well`.
use noneq::dynamics::{Model, PhasePoint};
use noneq::error::SimError;
use noneq::identities::{entropy, ift, run_ensemble, BetaH};
use noneq::integrators::Rk4;
use noneq::stats::gate::{Gate, Verdict};
use noneq::toy::Phase1;
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// U(x) = a (x^2 - 1)^2, friction coefficient gamma, m = 1.
#[derive(Clone, Copy)]
pub struct DoubleWell {
    a: f64,
    gamma: f64,
}

impl Model for DoubleWell {
    type State = Phase1;
    fn velocity(&self, s: &Phase1, _t: f64, out: &mut Phase1) {
        out.x = s.p;
        out.p = -4.0 * self.a * s.x * (s.x * s.x - 1.0) - self.gamma * s.p / (1.0 + s.p * s.p);
    }
    fn contraction(&self, s: &Phase1, _t: f64) -> f64 {
        let q = 1.0 + s.p * s.p;
        -self.gamma * (1.0 - s.p * s.p) / (q * q)
    }
    fn energy(&self, s: &Phase1, _t: f64) -> f64 {
        0.5 * s.p * s.p + self.a * (s.x * s.x - 1.0).powi(2)
    }
    fn conjugate(&self) -> Self {
        let gamma = -self.gamma;
        DoubleWell { gamma, ..*self }
    }
    fn time_reversal(&self, s: &Phase1) -> Phase1 {
        Phase1 { x: s.x, p: -s.p }
    }
    fn check_finite(&self, s: &Phase1, step: u64, time: f64) -> Result<(), SimError> {
        let cause = "non-finite state".into();
        let ok = s.coordinates().iter().all(|c| c.is_finite());
        ok.then_some(()).ok_or(SimError::BlowUp {
            step,
            time,
            particle: 0,
            cause,
        })
    }
}

/// Canonical start at `beta`: p Gaussian, x by rejection from e^{-beta U} on [-3, 3].
fn canonical(model: &DoubleWell, beta: f64, rng: &mut rand_pcg::Pcg64) -> Phase1 {
    let p = Normal::new(0.0, beta.powf(-0.5))
        .expect("width")
        .sample(rng);
    loop {
        let x = rng.random_range(-3.0..3.0);
        if rng.random::<f64>() < (-beta * model.energy(&Phase1 { x, p: 0.0 }, 0.0)).exp() {
            return Phase1 { x, p };
        }
    }
}

/// The example's gates (it panics unless they decide as stated).
pub fn main() {
    let (m, b) = (DoubleWell { a: 1.0, gamma: 0.8 }, 1.0);
    // 20,000 paths of RK4 steps of 0.005, recorded at t = 0.25, 0.5, 1.5, with int Lambda.
    let lam = move |s: &Phase1, t: f64| m.contraction(s, t);
    let (start, rec) = (
        |rng: &mut rand_pcg::Pcg64| canonical(&m, b, rng),
        [50, 100, 300],
    );
    let paths = run_ensemble(&m, &BetaH(b), || Rk4, start, 7, 20_000, 5e-3, &rec, &[&lam]);
    let paths = paths.expect("stable");
    let gate = |what: &str, t: f64| Gate::new(format!("double-well {what} at t = {t}"), 1e-3);
    let show = |v: Verdict, pass: bool| {
        println!("{v}");
        assert_eq!(v.is_pass(), pass, "{v}");
    };
    for (k, &t) in paths.times.iter().enumerate() {
        let (w, lambda) = (&paths.integral[k], &paths.extras[0][k]);
        let df = ift(w).free_energy_estimate();
        show(gate("IFT Delta F = 0", t).check_equal(&df, 0.0), true);
        show(gate("S(t) >= 0", t).check_at_least(&entropy(w), 0.0), true);
        // Negative control: Omega without its -Lambda term (int Omega + int Lambda) must fail.
        let dropped: Vec<f64> = w.iter().zip(lambda).map(|(w, l)| w + l).collect();
        let control = ift(&dropped).free_energy_estimate();
        show(
            gate("IFT with Lambda dropped", t).check_equal(&control, 0.0),
            false,
        );
    }
}
