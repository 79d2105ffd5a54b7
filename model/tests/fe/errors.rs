//! Bad input: every rejection names the field, the value and the bound.

use corti_model::fe::{FeError, FeModel, FeParams, MeshParams, Ordering, SolveError, Solver, Stiffness, Workspace};
use faer::c64;

fn build(p: FeParams, m: MeshParams) -> Result<FeModel, FeError> {
    FeModel::new(p, m, Ordering::NestedDissection)
}

fn field_of(e: &FeError) -> &str {
    match e {
        FeError::OutOfRange(o) => &o.field,
        FeError::MeshTooCoarse { field, .. } => field,
        FeError::Solve { .. } => "solve",
    }
}

#[test]
fn bad_parameters_are_named() {
    let mesh = MeshParams { nx: 50, ny: 4, grading: 1.0 };
    let cases: Vec<(FeParams, &str)> = vec![
        (FeParams { length_m: -1.0, ..FeParams::default() }, "length_m"),
        (FeParams { chamber_height_m: 0.0, ..FeParams::default() }, "chamber_height_m"),
        (FeParams { chamber_height_m: f64::NAN, ..FeParams::default() }, "chamber_height_m"),
        (FeParams { helicotrema_gap_m: f64::INFINITY, ..FeParams::default() }, "helicotrema_gap_m"),
        (FeParams { fluid_density_kg_per_m3: -1000.0, ..FeParams::default() }, "fluid_density_kg_per_m3"),
        (FeParams { sound_speed_m_per_s: 0.0, ..FeParams::default() }, "sound_speed_m_per_s"),
        (FeParams { bm_mass_kg_per_m2: 0.0, ..FeParams::default() }, "bm_mass_kg_per_m2"),
        (FeParams { loss_factor: -0.2, ..FeParams::default() }, "loss_factor"),
        (
            FeParams { stiffness: Stiffness::Uniform { n_per_m3: f64::NAN }, ..FeParams::default() },
            "stiffness.n_per_m3",
        ),
        (
            FeParams {
                stiffness: Stiffness::GreenwoodPowerLaw { coefficient: -1.0, exponent: 2.0 },
                ..FeParams::default()
            },
            "stiffness.coefficient",
        ),
        (FeParams { stapes_displacement_m: 0.0, ..FeParams::default() }, "stapes_displacement_m"),
    ];
    for (p, field) in cases {
        let e = build(p, mesh).unwrap_err();
        assert_eq!(field_of(&e), field, "{e}");
        let text = e.to_string();
        assert!(text.contains(field) && text.contains("must be"), "{text}");
    }
    for (m, field) in [
        (MeshParams { nx: 2, ..mesh }, "nx"),
        (MeshParams { ny: 0, ..mesh }, "ny"),
        (MeshParams { grading: 0.5, ..mesh }, "grading"),
        (MeshParams { grading: f64::NAN, ..mesh }, "grading"),
    ] {
        assert_eq!(field_of(&build(FeParams::default(), m).unwrap_err()), field);
    }
}

#[test]
fn frequencies_outside_the_range_are_rejected() {
    let m = build(FeParams::default(), MeshParams { nx: 50, ny: 4, grading: 1.0 }).unwrap();
    for f in [0.0, -1.0, 30_000.5, f64::NAN, f64::INFINITY] {
        let e = m.solve(f).unwrap_err();
        assert_eq!(field_of(&e), "frequency_hz", "{f}: {e}");
    }
    assert!(m.solve(30_000.0).is_ok() || matches!(m.solve(30_000.0), Err(FeError::MeshTooCoarse { .. })));
}

#[test]
fn a_mesh_too_coarse_for_the_wave_says_which_frequency_and_field() {
    let m = build(FeParams::default(), MeshParams { nx: 60, ny: 8, grading: 1.0 }).unwrap();
    let e = m.solve(300.0).unwrap_err();
    match &e {
        FeError::MeshTooCoarse { frequency_hz, field, elements_per_wavelength, .. } => {
            assert_eq!(*frequency_hz, 300.0);
            assert_eq!(*field, "nx");
            assert!(*elements_per_wavelength < 6.0);
        }
        other => panic!("expected MeshTooCoarse, got {other}"),
    }
    assert!(e.to_string().contains("300 Hz") && e.to_string().contains("nx"));
    // Across: one element per chamber does not resolve the near field.
    let thin = build(FeParams::default(), MeshParams { nx: 800, ny: 1, grading: 1.0 }).unwrap();
    match thin.solve(4000.0) {
        Err(FeError::MeshTooCoarse { field: "ny", .. }) => {}
        other => panic!("expected MeshTooCoarse across, got {other:?}"),
    }
}

/// A singular matrix (a pure-Neumann Laplacian: constants are in its null space) is reported,
/// not returned as numbers.
#[test]
fn a_singular_matrix_is_reported() {
    let n: usize = 50;
    let mut col_ptr = vec![0];
    let mut row_idx = Vec::new();
    let mut values = Vec::new();
    for j in 0..n {
        for i in j.saturating_sub(1)..(j + 2).min(n) {
            row_idx.push(i);
            let d = if j == 0 || j == n - 1 { 1.0 } else { 2.0 };
            values.push(c64::new(if i == j { d } else { -1.0 }, 0.0));
        }
        col_ptr.push(row_idx.len());
    }
    let coords: Vec<(u32, u32)> = (0..n as u32).map(|i| (i, 0)).collect();
    let b: Vec<c64> = (0..n).map(|i| c64::new(if i == 0 { 1.0 } else { 0.0 }, 0.0)).collect();
    for ordering in [Ordering::NestedDissection, Ordering::Amd] {
        let s = Solver::new(&col_ptr, &row_idx, &coords, ordering).unwrap();
        match s.solve(&values, &b, &mut Workspace::default()) {
            Err(SolveError::Singular { .. } | SolveError::IllConditioned { .. }) => {}
            other => panic!("expected a singular matrix, got {other:?}"),
        }
        // The same matrix made regular (a Dirichlet end) solves to a small residual.
        let mut regular = values.clone();
        regular[0] = c64::new(3.0, 0.0);
        let (x, info) = s.solve(&regular, &b, &mut Workspace::default()).unwrap();
        assert!(info.relative_residual <= 1e-12);
        assert!(x.iter().all(|z| z.re.is_finite()));
    }
}

#[test]
fn unknown_keys_in_a_parameter_file_are_rejected() {
    let e = serde_json::from_str::<FeParams>(r#"{"length_m": 0.035, "hieght": 1}"#).unwrap_err();
    assert!(e.to_string().contains("hieght"));
    let p: FeParams = serde_json::from_str(r#"{"stiffness": {"uniform": {"n_per_m3": 1e8}}}"#).unwrap();
    assert_eq!(p.stiffness, Stiffness::Uniform { n_per_m3: 1e8 });
}
