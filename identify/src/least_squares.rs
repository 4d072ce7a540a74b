//! Prediction-error identification: Levenberg-Marquardt on all records jointly.
//!
//! Every record is simulated with the model's exact response from rest to its input (eq. 15's
//! step response with u_E from eq. 14, or, for a record whose board ramped its duty, the exact
//! response to that ramp of u_E, see [`EffectiveInput`]) and compared to what was measured,
//! sample by sample: the controller's speed readings when the record has them (each the
//! model's stroke differenced over the reading's counting window, or its speed for window 0),
//! else the stroke; with readings before the step as well, which fix the ringing each record
//! carries over. The parameters are (a, k2, k1, ω, low edge, high edge) shared by all records
//! plus each record's initial stroke (fitted only on stroke); the fit starts from another
//! estimate (the paper method's), because the cost in ω is many-valued over seconds of
//! oscillation and needs a start within a fraction of a period's drift. When the start's k1 is
//! not identified (see [`Confidence`]) the fit keeps k1 = 0 and ω fixed: the stroke then does
//! not depend on ω.
//!
//! Why the speed readings on records taken in real time: the host stamps each reading when its
//! request went out, and the scheduling jitter of that stamp moves a count by the speed times
//! the jitter (tens of µm), which swamps eq. 9's oscillation (6 µm) and leaves the stroke's
//! cost flat in ω and k1; the same jitter moves a speed reading by the acceleration times it,
//! a few hundredths of a mm/s.

use nalgebra::{DMatrix, DVector};

use super::dataset::{StepRecord, Trace};
use super::error::IdentifyError;
use super::identified::{prepare, Confidence, Identified, IdentifyOptions, Interval, Method};
use platform_model::actuator::{first_order_shape, second_order_shape};
use platform_model::{ActuatorModel, DeadZone};

use super::model::{fit_error, EffectiveInput};
use super::paper::{check_plant, identify_paper_with};

/// Iterations after which an unfinished fit is an error.
const MAX_ITERATIONS: usize = 200;

/// An accepted step that lowers the cost by less than this fraction ends the fit.
const RELATIVE_TOLERANCE: f64 = 1e-12;

/// Damping beyond which no step lowers the cost: the fit sits in its minimum.
const MAX_DAMPING: f64 = 1e12;

/// Number of shared parameters: a, k2, k1, ω, low edge, high edge.
const SHARED: usize = 6;
const A: usize = 0;
const K2: usize = 1;
const K1: usize = 2;
const OMEGA: usize = 3;
const LOW: usize = 4;
const HIGH: usize = 5;

/// Parameters of each record: its initial stroke, the cos ωτ and sin ωτ parts of the speed
/// still ringing from before its step (eq. 9's second-order part is undamped), and, for a step
/// through the board's duty ramp, when the ramp really began after the duty command: the board
/// moves it on its own control ticks (1 ms on a RoboClaw), whose phase the host cannot see, and
/// half a tick moves the transient by as much as the oscillation's whole k1·u_E.
const PER_RECORD: usize = 4;
const OFFSET: usize = 0;
const RING_COS: usize = 1;
const RING_SIN: usize = 2;
const RAMP_DELAY: usize = 3;

/// Time step of the central difference that gives the model's speed for the ramp delay's
/// derivative, s.
const DELAY_STEP_S: f64 = 1e-6;

/// Index of record `r`'s parameter `which`.
fn record_index(r: usize, which: usize) -> usize {
    SHARED + PER_RECORD * r + which
}

/// Refines a start (usually [`identify_paper`](super::identify_paper)'s result) by least
/// squares on the stroke, with default options.
pub fn identify_least_squares(
    records: &[StepRecord],
    start: &Identified,
) -> Result<Identified, IdentifyError> {
    identify_least_squares_with(records, start, &IdentifyOptions::default())
}

/// Runs the paper method and refines its result by least squares, with default options.
pub fn identify_both(records: &[StepRecord]) -> Result<(Identified, Identified), IdentifyError> {
    let options = IdentifyOptions::default();
    let paper = identify_paper_with(records, &options)?;
    let fitted = identify_least_squares_with(records, &paper, &options)?;
    Ok((paper, fitted))
}

/// Refines a start by least squares on the stroke of all records; known dead-zone edges in
/// `options` stay fixed.
pub fn identify_least_squares_with(
    records: &[StepRecord],
    start: &Identified,
    options: &IdentifyOptions,
) -> Result<Identified, IdentifyError> {
    let traces = prepare(records, options)?;
    check_plant(&start.plant)?;
    let dead_zone = options.dead_zone.unwrap_or(start.dead_zone);
    let n = SHARED + PER_RECORD * traces.len();
    let mut free = vec![true; n];
    if options.dead_zone.is_some() {
        free[LOW] = false;
        free[HIGH] = false;
    }
    if !start.confidence.k1_identified {
        free[K1] = false;
        free[OMEGA] = false;
    }
    for (r, tr) in traces.iter().enumerate() {
        // A speed does not see the initial stroke; the ringing is read from the speeds.
        let speeds = !tr.measured_speed.is_empty();
        free[record_index(r, OFFSET)] = !speeds;
        free[record_index(r, RING_COS)] = speeds && free[OMEGA];
        free[record_index(r, RING_SIN)] = speeds && free[OMEGA];
        free[record_index(r, RAMP_DELAY)] = tr.ramp_v_per_s.is_some();
    }

    let mut p = DVector::zeros(n);
    p[A] = start.plant.a;
    p[K2] = start.plant.k2;
    p[K1] = start.plant.k1;
    p[OMEGA] = start.plant.omega;
    p[LOW] = dead_zone.low_v;
    p[HIGH] = dead_zone.high_v;
    for (r, tr) in traces.iter().enumerate() {
        p[record_index(r, OFFSET)] = best_offset(tr, &plant_of(&p), &dead_zone_of(&p));
    }

    let mut normal = normal_equations(&traces, &p, &free);
    let mut damping = 1e-3;
    let mut iterations = 0;
    loop {
        if iterations == MAX_ITERATIONS {
            return Err(IdentifyError::NotConverged {
                iterations,
                cost: normal.cost,
            });
        }
        iterations += 1;
        let Some(candidate) = damped_step(&normal, &p, damping) else {
            damping *= 10.0;
            if damping > MAX_DAMPING {
                break;
            }
            continue;
        };
        let trial = normal_equations(&traces, &candidate, &free);
        if trial.cost.is_finite() && trial.cost < normal.cost && valid(&candidate) {
            let gain = (normal.cost - trial.cost) / normal.cost;
            p = candidate;
            normal = trial;
            damping = (damping / 3.0).max(1e-12);
            if gain < RELATIVE_TOLERANCE {
                break;
            }
        } else {
            damping *= 4.0;
            if damping > MAX_DAMPING {
                break;
            }
        }
    }

    let plant = plant_of(&p);
    let dead_zone = dead_zone_of(&p);
    check_plant(&plant)?;
    let confidence = if free[K1] {
        confidence_of(&normal, &free, &p).unwrap_or(start.confidence)
    } else {
        start.confidence
    };
    Ok(Identified {
        method: Method::LeastSquares,
        plant,
        dead_zone,
        fit: fit_error(&traces, &plant, &dead_zone),
        steps: start.steps.clone(),
        confidence,
    })
}

/// 95 % intervals of ω and k1 from the fit's covariance σ²·(JᵀJ)⁻¹, σ² the residual variance;
/// `None` when JᵀJ is singular. Residuals that are not independent (the speed readings'
/// quantisation, ringing) make it narrower than the truth; the paper method's interval, from
/// the scatter over steps, does not share that.
fn confidence_of(normal: &Normal, free: &[bool], p: &DVector<f64>) -> Option<Confidence> {
    let n_free = free.iter().filter(|&&f| f).count();
    let dof = normal.residuals.checked_sub(n_free).filter(|&d| d > 0)?;
    let variance = normal.cost / dof as f64;
    let inverse = normal.jtj.clone().try_inverse()?;
    let half = |i: usize| 1.96 * (variance * inverse[(i, i)]).max(0.0).sqrt();
    let interval = |i: usize| Interval {
        low: p[i] - half(i),
        high: p[i] + half(i),
    };
    let k1 = interval(K1);
    Some(Confidence {
        omega: interval(OMEGA),
        k1,
        k1_estimate: p[K1],
        k1_identified: k1.low > 0.0,
    })
}

/// Eq. 9's parameters in a parameter vector.
fn plant_of(p: &DVector<f64>) -> ActuatorModel {
    ActuatorModel {
        a: p[A],
        omega: p[OMEGA],
        k1: p[K1],
        k2: p[K2],
    }
}

/// Eq. 14's edges in a parameter vector.
fn dead_zone_of(p: &DVector<f64>) -> DeadZone {
    DeadZone {
        low_v: p[LOW],
        high_v: p[HIGH],
    }
}

/// Keeps the search among physical models.
fn valid(p: &DVector<f64>) -> bool {
    p.iter().all(|x| x.is_finite()) && p[A] > 0.0 && p[OMEGA] > 0.0 && p[LOW] < p[HIGH]
}

/// The initial stroke that best explains a record under a model.
fn best_offset(tr: &Trace, plant: &ActuatorModel, dz: &DeadZone) -> f64 {
    let input = EffectiveInput::new(tr.u_d, tr.ramp_v_per_s, dz);
    let sum: f64 = tr
        .tau
        .iter()
        .zip(&tr.stroke)
        .map(|(&t, &y)| y - input.stroke(plant, t))
        .sum();
    sum / tr.tau.len() as f64
}

/// Gauss-Newton normal equations JᵀJ, Jᵀr and the cost Σr² at a parameter vector.
struct Normal {
    jtj: DMatrix<f64>,
    jtr: DVector<f64>,
    cost: f64,
    residuals: usize,
}

fn normal_equations(traces: &[Trace], p: &DVector<f64>, free: &[bool]) -> Normal {
    let n = p.len();
    let mut jtj = DMatrix::zeros(n, n);
    let mut jtr = DVector::zeros(n);
    let mut cost = 0.0;
    let mut residuals = 0;
    let (a, k2, k1, omega) = (p[A], p[K2], p[K1], p[OMEGA]);
    for (r, tr) in traces.iter().enumerate() {
        let offset_index = record_index(r, OFFSET);
        let (ring_cos, ring_sin) = (record_index(r, RING_COS), record_index(r, RING_SIN));
        let delay_index = record_index(r, RAMP_DELAY);
        let delay = p[delay_index];
        // Eq. 14: which edge the step acts beyond, if any.
        let (u_e, edge) = if tr.u_d > p[HIGH] {
            (tr.u_d - p[HIGH], Some(HIGH))
        } else if tr.u_d < p[LOW] {
            (tr.u_d - p[LOW], Some(LOW))
        } else {
            (0.0, None)
        };
        // The model's stroke above its initial value at τ, and its derivatives in the shared
        // parameters (a, k2, k1, ω, the edge acted beyond) and in the record's ramp delay.
        let (plant, dead_zone) = (plant_of(p), dead_zone_of(p));
        let shapes = |tau: f64| -> (f64, [f64; 6]) {
            if tau <= 0.0 || u_e == 0.0 {
                return (0.0, [0.0; 6]);
            }
            if let Some(rate) = tr.ramp_v_per_s {
                let t = tau - delay;
                let (model, d) = ramped_shapes(tr.u_d, rate, &plant, &dead_zone, t);
                let input = EffectiveInput::new(tr.u_d, Some(rate), &dead_zone);
                let speed = (input.stroke(&plant, t + DELAY_STEP_S)
                    - input.stroke(&plant, t - DELAY_STEP_S))
                    / (2.0 * DELAY_STEP_S);
                return (model, [d[0], d[1], d[2], d[3], d[4], -speed]);
            }
            let s2 = second_order_shape(omega, tau);
            let s1 = first_order_shape(a, tau);
            let decay = (-a * tau).exp();
            // ∂/∂a of (aτ − 1 + e^{−aτ})/a².
            let ds1_da = (tau - tau * decay) / (a * a) - 2.0 * s1 / a;
            // ∂/∂ω of τ − sin(ωτ)/ω.
            let ds2_dw = (omega * tau).sin() / (omega * omega) - tau * (omega * tau).cos() / omega;
            (
                u_e * (k1 * s2 + k2 * s1),
                [
                    u_e * k2 * ds1_da,
                    u_e * s1,
                    u_e * s2,
                    u_e * k1 * ds2_dw,
                    -(k1 * s2 + k2 * s1),
                    0.0,
                ],
            )
        };
        let mut add = |model: f64, d: [f64; 6], record: Option<[f64; 3]>, y: f64| {
            let mut row = [(0usize, 0.0f64); SHARED + PER_RECORD];
            let mut len = 0;
            let mut push = |index: usize, value: f64| {
                if free[index] {
                    row[len] = (index, value);
                    len += 1;
                }
            };
            let mut model = model;
            let mut d_omega = d[3];
            match record {
                // Stroke: the initial stroke adds.
                None => {
                    push(offset_index, 1.0);
                    model += p[offset_index];
                }
                // Speed: the ringing's cos and sin bases and its ω-derivative.
                Some([basis_cos, basis_sin, ring_d_omega]) => {
                    push(ring_cos, basis_cos);
                    push(ring_sin, basis_sin);
                    model += p[ring_cos] * basis_cos + p[ring_sin] * basis_sin;
                    d_omega += ring_d_omega;
                }
            }
            if u_e != 0.0 {
                push(A, d[0]);
                push(K2, d[1]);
                push(K1, d[2]);
                push(delay_index, d[5]);
            }
            push(OMEGA, d_omega);
            if let (Some(edge), true) = (edge, u_e != 0.0) {
                push(edge, d[4]);
            }
            let residual = y - model;
            cost += residual * residual;
            residuals += 1;
            for &(i, vi) in &row[..len] {
                jtr[i] += vi * residual;
                for &(j, vj) in &row[..len] {
                    jtj[(i, j)] += vi * vj;
                }
            }
        };
        if tr.measured_speed.is_empty() {
            for (&tau, &y) in tr.tau.iter().zip(&tr.stroke) {
                let (model, d) = shapes(tau);
                add(model, d, None, y);
            }
        } else {
            // The ringing's stroke-level bases sin(ωt)/ω and −cos(ωt)/ω, and their
            // ω-derivatives weighted by the ringing's parts.
            let (c, s_) = (p[ring_cos], p[ring_sin]);
            let ring = |t: f64| {
                let (sin, cos) = (omega * t).sin_cos();
                let d = c * (t * cos / omega - sin / (omega * omega))
                    + s_ * (t * sin / omega + cos / (omega * omega));
                (sin / omega, -cos / omega, d)
            };
            for s in tr.rest_speed.iter().chain(&tr.measured_speed) {
                let ((hi, dhi), (lo, dlo)) = (shapes(s.tau_hi), shapes(s.tau_lo));
                let span = s.tau_hi - s.tau_lo;
                let d = std::array::from_fn(|k| (dhi[k] - dlo[k]) / span);
                let (rh, rl) = (ring(s.tau_hi), ring(s.tau_lo));
                let bases = [
                    (rh.0 - rl.0) / span,
                    (rh.1 - rl.1) / span,
                    (rh.2 - rl.2) / span,
                ];
                add((hi - lo) / span, d, Some(bases), s.speed);
            }
        }
    }
    for (i, &is_free) in free.iter().enumerate() {
        if !is_free {
            jtj[(i, i)] = 1.0;
        }
    }
    Normal {
        jtj,
        jtr,
        cost,
        residuals,
    }
}

/// The stroke of a step to `u_d` ramped at `rate` V/s, τ after it, and its derivatives in
/// (a, k2, k1, ω, the edge acted beyond): exact in the gains (the stroke is linear in them),
/// by central differences in the others (the ramp's start and rise move with the edge).
fn ramped_shapes(
    u_d: f64,
    rate: f64,
    plant: &ActuatorModel,
    dz: &DeadZone,
    tau: f64,
) -> (f64, [f64; 5]) {
    let at = |plant: &ActuatorModel, dz: &DeadZone| {
        EffectiveInput::new(u_d, Some(rate), dz).stroke(plant, tau)
    };
    let gain_only = |k1: f64, k2: f64| at(&ActuatorModel { k1, k2, ..*plant }, dz);
    let central = |x: f64, shifted: &dyn Fn(f64) -> f64| {
        let h = DIFFERENCE_STEP * x.abs().max(DIFFERENCE_FLOOR);
        (shifted(x + h) - shifted(x - h)) / (2.0 * h)
    };
    let d_a = central(plant.a, &|a| at(&ActuatorModel { a, ..*plant }, dz));
    let d_omega = central(plant.omega, &|omega| {
        at(&ActuatorModel { omega, ..*plant }, dz)
    });
    let d_edge = if u_d > 0.0 {
        central(dz.high_v, &|high_v| at(plant, &DeadZone { high_v, ..*dz }))
    } else {
        central(dz.low_v, &|low_v| at(plant, &DeadZone { low_v, ..*dz }))
    };
    (
        at(plant, dz),
        [
            d_a,
            gain_only(0.0, 1.0),
            gain_only(1.0, 0.0),
            d_omega,
            d_edge,
        ],
    )
}

/// Relative step of the central differences in [`ramped_shapes`]: their truncation error
/// (step²) and rounding (ε/step) both stay near 1e-10 of the derivative.
const DIFFERENCE_STEP: f64 = 1e-6;

/// Least magnitude a parameter's step is scaled from (an edge may sit at 0 V).
const DIFFERENCE_FLOOR: f64 = 1e-3;

/// Parameters after one Levenberg-Marquardt step, (JᵀJ + λ·diag JᵀJ) δ = Jᵀr.
fn damped_step(normal: &Normal, p: &DVector<f64>, damping: f64) -> Option<DVector<f64>> {
    let mut m = normal.jtj.clone();
    for i in 0..m.nrows() {
        let d = normal.jtj[(i, i)].max(f64::MIN_POSITIVE);
        m[(i, i)] += damping * d;
    }
    let delta = m.cholesky()?.solve(&normal.jtr);
    delta.iter().all(|x| x.is_finite()).then(|| p + delta)
}
