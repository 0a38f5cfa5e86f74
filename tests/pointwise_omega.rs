//! Exploratory (to be replaced).
mod common;

use noneq::dynamics::PhasePoint;
use noneq::engine::path::{run_path, FixedSteps, LastPoint};
use noneq::granular::options::{LinearDashpot, Sheared};
use noneq::granular::{paper, Configuration, Granular};
use noneq::identities::prepared_start::PointwiseRate;
use noneq::identities::{BetaH, PreparedStart};
use noneq::integrators::Leapfrog;
use noneq::protocol::{Segment, ShearSchedule, Stretch};
use std::time::Instant;

type Paper = Granular<LinearDashpot, Sheared>;

fn dynamics(gdot: f64) -> Paper {
    paper::system(LinearDashpot { zeta: paper::ZETA }, Sheared { gdot })
}

fn preparation(t0: f64, dt: f64) -> Segment {
    ShearSchedule {
        gdot0: 0.1,
        t0,
        gdot1: 0.2,
    }
    .segments(0.0, dt, 0.03)
    .remove(0)
}

fn prepared(start: &Configuration, prep: &Segment) -> Configuration {
    let mut s = start.clone();
    let mut last = LastPoint(None);
    run_path(
        dynamics,
        &mut Leapfrog::new(),
        &BetaH(paper::BETA),
        &FixedSteps,
        std::slice::from_ref(prep),
        &mut s,
        &mut last,
    )
    .expect("runs");
    s
}

fn info(prep: &Segment, refine: u64) -> PreparedStart<Paper> {
    PreparedStart {
        beta: paper::BETA,
        first: dynamics(prep.gdot),
        second: dynamics(0.2),
        preparation: prep
            .stretches
            .iter()
            .map(|s| Stretch {
                start: s.start,
                steps: s.steps * refine,
                dt: s.dt / refine as f64,
            })
            .collect(),
        drop_contraction: false,
        rate: PointwiseRate::EventTangent,
    }
}

#[test]
#[ignore = "exploration"]
fn explore() {
    for t0 in [0.03, 0.3, 1.0] {
        let prep = preparation(t0, paper::DT);
        for i in 0..3 {
            let s = prepared(&common::paper_canonical(84, i), &prep);
            let base = info(&prep, 1);
            let w = base.shear_direction(&s).unwrap();
            let (past, il, _) = base.information_tangent::<false>(&s, &w).unwrap();
            let (past2, il2) = base.past(&s).unwrap();
            let same = past == past2 && il == il2;
            let fd = |inf: &PreparedStart<Paper>, h: f64| {
                let (mut a, mut b) = (s.clone(), s.clone());
                a.axpy(h, &w);
                b.axpy(-h, &w);
                (inf.at_switch(&a) - inf.at_switch(&b)) / (2.0 * h)
            };
            let mut row = format!(
                "t0 {t0} start {i} same {same}: fd(1e-5) {:.6} fd(1e-7) {:.6}",
                fd(&base, 1e-5),
                fd(&base, 1e-7)
            );
            for k in [1u64, 2, 4, 8, 16] {
                let inf = info(&prep, k);
                let t = Instant::now();
                let n = inf.information_tangent::<false>(&s, &w).unwrap().2;
                let e = inf.information_tangent::<true>(&s, &w).unwrap().2;
                let el = t.elapsed().as_secs_f64() / 2.0;
                row += &format!("\n   k {k}: naive {n:.6} event {e:.6}  ({el:.2e} s)  fd1e-3 {:.6} fd3e-3 {:.6}", fd(&inf, 1e-3), fd(&inf, 3e-3));
            }
            println!("{row}");
        }
    }
}
