//! Shared by the benches: the yardstick every figure is divided by.

use nalgebra::Vector3;
use noneq::granular::paper;
use noneq::granular::Configuration;

/// The yardstick: the plainest correct step of the same system, written out here. Velocity
/// Verlet of N spheres with spring-dashpot forces over all pairs (the dashpot at the
/// half-step momenta, explicit), minimum image by `round`, no shear, no bookkeeping.
pub struct PlainStep {
    /// Cell edge L.
    pub length: f64,
    /// Forces of the last evaluation.
    pub force: Vec<Vector3<f64>>,
}

impl PlainStep {
    /// The forces at (r, p) into `force`.
    pub fn forces(&mut self, r: &[Vector3<f64>], p: &[Vector3<f64>]) {
        let l = self.length;
        self.force.iter_mut().for_each(|f| *f = Vector3::zeros());
        for i in 0..r.len() {
            for j in i + 1..r.len() {
                let mut d = r[i] - r[j];
                d.iter_mut().for_each(|x| *x -= (*x / l).round() * l);
                let r2 = d.norm_squared();
                if r2 < 1.0 {
                    let dist = r2.sqrt();
                    let n = d / dist;
                    let g = (p[i] - p[j]).dot(&n);
                    let f = n * ((1.0 - dist) - paper::ZETA * g);
                    self.force[i] += f;
                    self.force[j] -= f;
                }
            }
        }
    }

    /// One step of dt.
    pub fn step(&mut self, c: &mut Configuration, dt: f64) {
        let h = 0.5 * dt;
        for (p, f) in c.p.iter_mut().zip(&self.force) {
            *p += h * f;
        }
        for (r, p) in c.r.iter_mut().zip(&c.p) {
            *r += dt * p;
            r.iter_mut()
                .for_each(|x| *x -= (*x / self.length).floor() * self.length);
        }
        self.forces(&c.r, &c.p);
        for (p, f) in c.p.iter_mut().zip(&self.force) {
            *p += h * f;
        }
    }
}
