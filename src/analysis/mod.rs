//! Offline analysis: pure functions from recorded messages to polars DataFrames, and from
//! DataFrames to results. Nothing here reads files or knows the solver. One file per kind of
//! result; every item is re-exported here, so callers name `analysis::flow_summary`.

use crate::data::Diagnostics;
use crate::data::TracerRecord;
use crate::data::{
    Directional, FlowSetup, ParticleCounts, ParticleKind, ParticlesMsg, PlumeScales, PlumeSetup,
    Porosity, RunSummary,
};
use crate::exact::{channel_profile_error, Channel};
use polars::prelude::*;
use serde::Serialize;

mod cell;
mod convergence;
mod diffusion;
mod dispersion;
mod flow;

pub use cell::*;
pub use convergence::*;
pub use diffusion::*;
pub use dispersion::*;
pub use flow::*;

/// The /diagnostics series as a DataFrame (one row per record).
pub fn diagnostics_frame(d: &[Diagnostics]) -> PolarsResult<DataFrame> {
    let col = |f: &dyn Fn(&Diagnostics) -> f64| d.iter().map(f).collect::<Vec<f64>>();
    df!(
        "time" => col(&|x| x.time),
        "step" => d.iter().map(|x| x.step).collect::<Vec<u64>>(),
        "tau" => col(&|x| x.tau),
        "v_x" => col(&|x| x.darcy_velocity[0]),
        "v_y" => col(&|x| x.darcy_velocity[1]),
        "u_max" => col(&|x| x.u_max),
        "drag_dimensionless" => col(&|x| x.drag_dimensionless.unwrap_or(f64::NAN)),
        "reynolds" => col(&|x| x.reynolds),
        "mach" => col(&|x| x.mach),
        "max_density_deviation" => col(&|x| x.max_density_deviation),
        "kinetic_energy" => col(&|x| x.kinetic_energy),
        "mass" => col(&|x| x.mass),
        "porosity_represented" => col(&|x| x.porosity_represented),
        "velocity_noise" => col(&|x| x.velocity_noise),
        "min_separation" => col(&|x| x.min_separation),
    )
}

/// Rows with `from <= time <= to`.
pub fn window(df: &DataFrame, from: Option<f64>, to: Option<f64>) -> PolarsResult<DataFrame> {
    let t = df.column("time")?.f64()?;
    let mask: BooleanChunked = t
        .iter()
        .map(|v| v.map(|v| from.is_none_or(|f| v >= f) && to.is_none_or(|e| v <= e)))
        .collect();
    df.filter(&mask)
}

/// A column as a plain vector.
pub fn values(df: &DataFrame, name: &str) -> PolarsResult<Vec<f64>> {
    Ok(df
        .column(name)?
        .f64()?
        .iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// M2 growing as 2 D(t) t with D rising to a plateau: the windows see the rise, the
    /// approach calls the plateau levelled and compares its last window with a given value.
    #[test]
    fn the_running_coefficient_finds_its_plateau() {
        let t: Vec<f64> = (0..=400).map(|k| k as f64).collect();
        // dM2/dt = 2 D(t), D(t) = 1 - exp(-t / 20): M2 = 2 (t - 20 (1 - exp(-t / 20)))
        let m2: Vec<f64> = t
            .iter()
            .map(|&t| 2.0 * (t - 20.0 * (1.0 - (-t / 20.0f64).exp())))
            .collect();
        let mom =
            df!("time" => t.clone(), "t_rel" => t.clone(), "m2_L" => m2.clone(), "m2_T" => m2)
                .unwrap();
        let w = running_dispersion(&mom, 8).unwrap();
        assert_eq!(w.len(), 8);
        assert!(w[0].d_l < 0.7 && (w[7].d_l - 1.0).abs() < 1e-6, "{w:?}");
        let a = approach(&w, Some(1.02), 0.02).unwrap();
        assert!(
            a.levelled_off && (a.last_over_cell.unwrap() - 1.0 / 1.02).abs() < 1e-6,
            "{a:?}"
        );
        // cut short while still rising: not levelled
        let early = running_dispersion(&window(&mom, None, Some(60.0)).unwrap(), 6).unwrap();
        let b = approach(&early, None, 0.02).unwrap();
        assert!(!b.levelled_off && b.last_change > 0.02, "{b:?}");
        assert!(approach_note(&b, 0.02).contains("NOT levelled off"));
    }

    fn series(v: &[f64]) -> Vec<Diagnostics> {
        v.iter()
            .enumerate()
            .map(|(i, &v)| {
                let mut d: Diagnostics = serde_json::from_str(&format!("{{\"time\":{},\"step\":{i},\"tau\":0,\"darcy_velocity\":[{v},0],\"u_max\":0,\"drag\":[],\"drag_dimensionless\":null,\"reynolds\":0,\"mach\":0,\"max_density_deviation\":0,\"kinetic_energy\":0,\"mass\":0,\"porosity_represented\":0,\"velocity_noise\":0,\"min_separation\":0,\"tracers\":null,\"plume\":null}}", i as f64 * 0.01)).unwrap();
                d.step = i as u64;
                d
            })
            .collect()
    }

    #[test]
    fn an_oscillation_crossing_its_earlier_value_is_not_steady() {
        // the two ends of the 0.02 s window agree, the middle does not
        let osc = series(&[1.0, 1.3, 1.36, 1.33, 1.36]);
        assert!(!is_steady(&osc, [1.0, 0.0], 0.02, 1e-3));
        let flat = series(&[1.0, 1.3, 1.36, 1.3600, 1.3601]);
        assert!(is_steady(&flat, [1.0, 0.0], 0.02, 1e-3));
    }

    #[test]
    fn linear_fit_of_a_straight_line() {
        let (s, c, r) = linear_fit(&[0.0, 1.0, 2.0], &[1.0, 3.0, 5.0]).unwrap();
        assert!((s - 2.0).abs() < 1e-15 && (c - 1.0).abs() < 1e-15 && (r - 1.0).abs() < 1e-15);
    }

    #[test]
    fn richardson_recovers_the_limit_and_order_at_unequal_ratios() {
        // f = 1 + 0.3 N^-2 at N = 10, 14, 20 (ratios 1.4 and 1.43)
        let n = [10.0, 14.0, 20.0];
        let f = n.map(|x: f64| 1.0 + 0.3 * x.powi(-2));
        let e = richardson(n, f, 1.0);
        assert!(e.observed && (e.order - 2.0).abs() < 1e-9, "{e:?}");
        assert!((e.limit - 1.0).abs() < 1e-12, "{e:?}");
        // and at order 1.3 with equal ratios
        let n = [10.0, 20.0, 40.0];
        let f = n.map(|x: f64| 2.0 - 0.7 * x.powf(-1.3));
        let e = richardson(n, f, 2.0);
        assert!(
            e.observed && (e.order - 1.3).abs() < 1e-9 && (e.limit - 2.0).abs() < 1e-12,
            "{e:?}"
        );
    }

    #[test]
    fn richardson_falls_back_to_the_assumed_order_when_differences_do_not_shrink() {
        // non-monotone: the two finest at order 2
        let e = richardson([10.0, 20.0, 40.0], [1.0, 1.2, 1.1], 2.0);
        assert!(!e.observed && e.order == 2.0);
        assert!((e.limit - (1.1 - 0.1 / 3.0)).abs() < 1e-12, "{e:?}");
        // growing differences
        assert!(!richardson([10.0, 20.0, 40.0], [1.0, 1.1, 1.4], 2.0).observed);
    }

    #[test]
    fn non_physical_dispersion_results_are_flagged() {
        let d = |d_l: f64, d_t: f64| Dispersion {
            d_l,
            d_t,
            slope: 1.0,
            r: 1.0,
            slope_t: 1.0,
            r_t: 1.0,
            slope_m2: 1.0,
            r_m2: 1.0,
            m0: 1.0,
            from: 1.0,
            to: 2.0,
            notes: Vec::new(),
        };
        assert!(dispersion_notes(&d(1e-9, 1e-10), None).is_empty());
        let n = dispersion_notes(&d(1e-9, -1e-10), None);
        assert!(n.len() == 1 && n[0].starts_with("D_T is negative"), "{n:?}");
        let n = dispersion_notes(&d(-1e-9, 1e-10), None);
        assert!(n.len() == 1 && n[0].starts_with("D_L is negative"), "{n:?}");
        let slab = PlumeSetup {
            problem: crate::data::TransportProblem::Slab,
            d0: 1e-9,
            peclet_length: 1e-3,
        };
        let n = dispersion_notes(&d(1e-9, -1e-10), Some(&slab));
        assert!(n.len() == 1 && n[0].contains("slab"), "{n:?}");
        assert_eq!(measured_d_t(&d(1e-9, -1e-10), Some(&slab)), None);
    }
}
