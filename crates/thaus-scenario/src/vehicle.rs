//! The `[vehicle]` section: the hull of everything in the file — the simulated truth, the
//! estimators' models and the planner's model — and optionally, for a model-mismatch
//! study, a different hull for the controllers' models (`[vehicle.model]`).
//!
//! ```toml
//! [vehicle]
//! preset = "vlbv300"   # Table IV; the default when [vehicle] is absent
//! x_u = -5.0           # kg/s: any key given replaces the preset's value
//!
//! [vehicle.model]      # optional: the hull the controllers believe in
//! m = 25.08            # the truth's hull ([vehicle]) with these keys replaced
//! ```
//!
//! The keys are the coefficients of [`VehicleParams`], in the units and the SNAME signs of
//! Table IV (added mass and damping negative): `m` (kg), `iz` (kg·m²), `x_udot`, `y_vdot`
//! (kg), `n_rdot` (kg·m²/rad), `x_uu`, `y_vv` (kg/m), `n_rr` (kg·m²/rad²), and the optional
//! linear damping `x_u`, `y_v` (kg/s), `n_r` (kg·m²/(s·rad)), 0 unless given (Table IV has
//! none). The rules:
//!
//! * `[vehicle]` with `preset` starts from the preset and replaces the keys given
//!   ("preset + override"); without `preset` it must give all eight of `m` … `n_rr` (a hull
//!   half given is refused, naming the first key missing, rather than completed silently
//!   from Table IV). Without `[vehicle]` the hull is Table IV.
//! * `[vehicle.model]` starts from the truth's hull (`[vehicle]`, resolved) and replaces the
//!   keys given; with `preset` it starts from the preset instead. Without it, the
//!   controllers' models use the truth's hull. It cannot nest (`[vehicle.model.model]`).
//! * The hull must be physically possible ([`VehicleParams::validate`]): `m`, `iz` > 0, the
//!   effective masses m − X_u̇, m − Y_v̇ and inertia I_z − N_ṙ > 0, and every damping
//!   coefficient, quadratic and linear, ≤ 0 (damping opposes motion). Every key is finite,
//!   and at most [`MAX_HULL_COEFFICIENT`] in magnitude. Unknown keys are refused.
//!
//! The truth's hull drives the simulated plant (also the force map of the decoupled plant,
//! `world.vehicle = "decoupled"`); the models' hull drives every controller's robot EKF and
//! the planner's model of `[planning]`, with its exact Jacobians and through them the
//! chance constraints (`thaus plan` plans on the models' hull too).

use serde::Deserialize;
use thaus_core::InputError;
use thaus_core::validate::{self, compact};
use thaus_dynamics::VehicleParams;

use crate::fields::{missing, prefixed};

/// The largest magnitude accepted for a hull coefficient (in its unit: kg, kg·m², kg/m,
/// kg/s, …). The vLBV300's are below 50; a ship's mass is of the order of 10⁶ kg. Beyond,
/// a number is a unit slip, and its products with the state overflow sooner.
pub const MAX_HULL_COEFFICIENT: f64 = 1e7;

/// A hull preset, as written in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The vLBV300 of paper Table IV ([`VehicleParams::table_iv`]).
    Vlbv300,
}

impl Preset {
    /// The preset's coefficients.
    pub fn params(self) -> VehicleParams {
        match self {
            Preset::Vlbv300 => VehicleParams::table_iv(),
        }
    }
}

/// `[vehicle]` (and, with the same keys, `[vehicle.model]`): a preset and the coefficients
/// that replace its values. Every key is optional; see the module docs for the rules.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// The hull to start from.
    pub preset: Option<Preset>,
    /// In-air mass m (kg).
    pub m: Option<f64>,
    /// Yaw moment of inertia I_z (kg·m²).
    pub iz: Option<f64>,
    /// Surge added mass X_u̇ (kg), ≤ 0 for a real vehicle.
    pub x_udot: Option<f64>,
    /// Sway added mass Y_v̇ (kg).
    pub y_vdot: Option<f64>,
    /// Yaw added inertia N_ṙ (kg·m²/rad).
    pub n_rdot: Option<f64>,
    /// Quadratic surge damping X_{u|u|} (kg/m), ≤ 0.
    pub x_uu: Option<f64>,
    /// Quadratic sway damping Y_{v|v|} (kg/m), ≤ 0.
    pub y_vv: Option<f64>,
    /// Quadratic yaw damping N_{r|r|} (kg·m²/rad²), ≤ 0.
    pub n_rr: Option<f64>,
    /// Linear surge damping X_u (kg/s), ≤ 0; 0 unless given.
    pub x_u: Option<f64>,
    /// Linear sway damping Y_v (kg/s), ≤ 0; 0 unless given.
    pub y_v: Option<f64>,
    /// Linear yaw damping N_r (kg·m²/(s·rad)), ≤ 0; 0 unless given.
    pub n_r: Option<f64>,
    /// `[vehicle.model]`: the controllers' hull, if it differs from the truth's.
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub model: Option<Box<VehicleSpec>>,
}

/// The hulls of a scenario: the simulated truth's and the controllers' models'.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hulls {
    /// The truth's hull (`[vehicle]`).
    pub truth: VehicleParams,
    /// The hull of the estimators' and the planner's models (`[vehicle.model]`, else the
    /// truth's).
    pub model: VehicleParams,
}

impl Default for Hulls {
    /// Table IV for both, as for a file without `[vehicle]`.
    fn default() -> Self {
        let p = Preset::Vlbv300.params();
        Self { truth: p, model: p }
    }
}

impl VehicleSpec {
    /// The coefficients given, by key, in [`VehicleParams`] order.
    fn keys(&self) -> [(&'static str, Option<f64>); 11] {
        [
            ("m", self.m),
            ("iz", self.iz),
            ("x_udot", self.x_udot),
            ("y_vdot", self.y_vdot),
            ("n_rdot", self.n_rdot),
            ("x_uu", self.x_uu),
            ("y_vv", self.y_vv),
            ("n_rr", self.n_rr),
            ("x_u", self.x_u),
            ("y_v", self.y_v),
            ("n_r", self.n_r),
        ]
    }

    /// The hull of this table at `path`: its preset, else `base`, with the keys given
    /// replaced; with neither, every coefficient but the linear damping must be given.
    fn hull(&self, path: &str, base: Option<&VehicleParams>) -> Result<VehicleParams, InputError> {
        let keys = self.keys();
        for (k, v) in keys {
            if let Some(v) = v {
                let field = format!("{path}.{k}");
                validate::finite(&field, v)?;
                if v.abs() > MAX_HULL_COEFFICIENT {
                    return Err(validate::out_of_range(
                        &field,
                        v,
                        &format!(
                            "of magnitude <= {} (a hull coefficient in SI units)",
                            compact(MAX_HULL_COEFFICIENT)
                        ),
                    ));
                }
            }
        }
        let start = match (self.preset, base) {
            (Some(p), _) => p.params(),
            (None, Some(b)) => *b,
            (None, None) => {
                // The linear damping (the last three) defaults to 0; the rest is required.
                if let Some((k, _)) = keys[..8].iter().find(|(_, v)| v.is_none()) {
                    return Err(missing(
                        &format!("{path}.{k}"),
                        "a hull without a preset gives all of m, iz, x_udot, y_vdot, n_rdot, \
                         x_uu, y_vv, n_rr (or preset = \"vlbv300\" to start from Table IV \
                         and replace some)",
                    ));
                }
                VehicleParams {
                    x_u: 0.0,
                    y_v: 0.0,
                    n_r: 0.0,
                    ..VehicleParams::table_iv()
                }
            }
        };
        let pick = |given: Option<f64>, default: f64| given.unwrap_or(default);
        let p = VehicleParams {
            m: pick(self.m, start.m),
            iz: pick(self.iz, start.iz),
            x_udot: pick(self.x_udot, start.x_udot),
            y_vdot: pick(self.y_vdot, start.y_vdot),
            n_rdot: pick(self.n_rdot, start.n_rdot),
            x_uu: pick(self.x_uu, start.x_uu),
            y_vv: pick(self.y_vv, start.y_vv),
            n_rr: pick(self.n_rr, start.n_rr),
            x_u: pick(self.x_u, start.x_u),
            y_v: pick(self.y_v, start.y_v),
            n_r: pick(self.n_r, start.n_r),
        };
        p.validate().map_err(|e| prefixed(path, e))?;
        Ok(p)
    }

    /// The truth's and the models' hulls of `[vehicle]` at `path` (`vehicle` in a file).
    ///
    /// # Errors
    ///
    /// `InputError` naming the first bad key under `path` or `path.model`: a coefficient not
    /// finite or larger in magnitude than [`MAX_HULL_COEFFICIENT`]; without `preset`, one of
    /// `m` … `n_rr` missing (`[vehicle]` only); a hull that [`VehicleParams::validate`]
    /// refuses (`m` or `iz` ≤ 0, an effective mass or inertia ≤ 0, named by its added-mass
    /// key, or a damping coefficient > 0); `path.model.model` given.
    pub fn hulls(&self, path: &str) -> Result<Hulls, InputError> {
        let truth = self.hull(path, None)?;
        let model = match &self.model {
            None => truth,
            Some(m) => {
                let mp = format!("{path}.model");
                if m.model.is_some() {
                    return Err(InputError::Invalid {
                        field: format!("{mp}.model"),
                        value: "given".into(),
                        reason: format!(
                            "[{mp}] is the controllers' hull; it has no model of its own"
                        ),
                    });
                }
                m.hull(&mp, Some(&truth))?
            }
        };
        Ok(Hulls { truth, model })
    }
}
