//! Loader tests: every error case of the brief, syntax variants, the shared lab files, and
//! property tests for number round-trips and garbage input.

use super::*;
use proptest::prelude::*;

fn load_str(text: &str, kind: Kind) -> Result<Dataset> {
    load_bytes(
        Path::new("t.csv"),
        text.as_bytes(),
        kind,
        &LoadOptions::default(),
    )
}

fn load_comma(text: &str, kind: Kind) -> Result<Dataset> {
    let opts = LoadOptions {
        decimal_comma: true,
    };
    load_bytes(Path::new("t.csv"), text.as_bytes(), kind, &opts)
}

/// The (line, column, message) of a CSV error; panics on anything else.
fn csv_err(r: Result<Dataset>) -> (usize, usize, String) {
    match r {
        Err(Error::Csv {
            line,
            column,
            message,
            ..
        }) => (line, column, message),
        other => panic!("expected a CSV error, got {other:?}"),
    }
}

/// Unit conversion multiplies by a factor like 1e-3 that is not exact in binary, so converted
/// values are compared to a few ulps.
fn assert_close(a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{a:?} vs {b:?}");
    for (x, y) in a.iter().zip(b) {
        assert!(
            (x - y).abs() <= 4.0 * f64::EPSILON * y.abs(),
            "{a:?} vs {b:?}"
        );
    }
}

fn free_bending(d: &Dataset) -> &FreeBending {
    match &d.data {
        Data::FreeBending(f) => f,
        other => panic!("not free-bending: {other:?}"),
    }
}

fn marchese_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/marchese2015")
}

#[test]
fn marchese_lab_files_load_as_free_bending() {
    let dir = marchese_data();
    let opts = LoadOptions::default();
    let pleated = load(
        &dir.join("free_bending_pleated.csv"),
        Kind::FreeBending,
        &opts,
    )
    .unwrap();
    // Four comment lines, the header on line 5, 18 data rows on lines 6..=23.
    assert_eq!(pleated.rows, 18);
    assert_eq!(pleated.trials(), 1);
    let fb = free_bending(&pleated);
    assert_eq!(fb.lines.first(), Some(&6));
    assert_eq!(fb.lines.last(), Some(&23));
    assert_close(&[fb.pressure[1]], &[4007.6]);
    assert_close(&[fb.pressure[17]], &[61535.7]);
    assert_close(&[fb.curvature[17]], &[17.91]);
    assert!(fb.trial.iter().all(String::is_empty));
    // Independently computed with `sha256sum`.
    assert_eq!(
        pleated.sha256,
        "6fd4c3fb4247c0c6368ec5b08934637a76fa3a97799668fbe2f664b5e613f9a2"
    );

    let ribbed = load(
        &dir.join("free_bending_ribbed.csv"),
        Kind::FreeBending,
        &opts,
    )
    .unwrap();
    assert_eq!(ribbed.rows, 15);
    let fb = free_bending(&ribbed);
    assert_eq!(fb.lines, (6..=20).collect::<Vec<_>>());
    assert_close(&[fb.pressure[14]], &[32448.5]);
    assert_close(&[fb.curvature[14]], &[29.3]);
    assert_eq!(
        ribbed.sha256,
        "8fb4ca92149a14891584f03c9d8814455076a23ecb6661a57a7a2d44191e2a11"
    );
    let summary = ribbed.summary();
    assert!(
        summary.contains("free-bending, 15 rows, 1 trial\n"),
        "{summary}"
    );
    assert!(summary.contains("pressure [kPa]"), "{summary}");
    assert!(summary.contains("0 .. 32.4485"), "{summary}");
    assert!(summary.contains("0 .. 29.3"), "{summary}");
}

#[test]
fn units_convert_to_si_and_columns_report_ranges() {
    let d = load_str(
        "t [ms],x [mm],y [cm],theta [deg]\n0,1,2,90\n500,-3,4,180\n",
        Kind::ComTrack,
    )
    .unwrap();
    let Data::ComTrack(c) = &d.data else { panic!() };
    let tr = &c.trials[0];
    assert_eq!(tr.label, "");
    assert_eq!(tr.t, vec![0.0, 0.5]);
    assert_close(&tr.x, &[0.001, -0.003]);
    assert_close(&tr.y, &[0.02, 0.04]);
    let theta = tr.theta.as_ref().unwrap();
    assert!((theta[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    assert!((theta[1] - std::f64::consts::PI).abs() < 1e-15);
    assert_eq!(tr.lines, vec![2, 3]);
    let x = &d.columns[1];
    assert_eq!(
        (x.name.as_str(), x.unit.as_str(), x.si_unit),
        ("x", "mm", "m")
    );
    assert_eq!((x.min, x.max), (-0.003, 0.001));
    let s = d.summary();
    assert!(s.contains("x [mm]") && s.contains("-3 .. 1"), "{s}");
    assert!(s.contains("theta [deg]") && s.contains("90 .. 180"), "{s}");
}

#[test]
fn comments_and_blank_lines_keep_true_line_numbers() {
    let text = "# a\n\n#b\nforce [N],span [mm]\n# mid\n1,2\n\n   \n,\n# more\n3,4\n\n\n";
    let d = load_str(text, Kind::ForceSpan).unwrap();
    let Data::ForceSpan(f) = &d.data else {
        panic!()
    };
    assert_eq!(f.lines, vec![6, 11]);
    assert_close(&f.span, &[0.002, 0.004]);
    assert_eq!(f.force, vec![1.0, 3.0]);
    // CRLF line ends and a byte-order mark (Excel) change nothing.
    let crlf = format!("\u{feff}{}", text.replace('\n', "\r\n"));
    let d2 = load_str(&crlf, Kind::ForceSpan).unwrap();
    assert_eq!(d2.data, d.data);
    // The error line is the true line too.
    let (line, col, msg) = csv_err(load_str(
        "# c\nforce [N],span [mm]\n\n# c\n1,x\n",
        Kind::ForceSpan,
    ));
    assert_eq!((line, col), (5, 2));
    assert!(msg.contains("`x`"), "{msg}");
}

#[test]
fn delimiters_and_decimal_comma() {
    let semi = load_str("pressure [kPa];curvature [1/m]\n1.5;2\n", Kind::FreeBending).unwrap();
    assert_eq!(free_bending(&semi).pressure, vec![1500.0]);
    let tab = load_str(
        "pressure [kPa]\tcurvature [1/m]\n1.5\t2\n",
        Kind::FreeBending,
    )
    .unwrap();
    assert_eq!(free_bending(&tab).curvature, vec![2.0]);
    let eu = load_comma(
        "pressure [bar];curvature [1/mm]\n1,5;0,25\n",
        Kind::FreeBending,
    )
    .unwrap();
    assert_eq!(free_bending(&eu).pressure, vec![150_000.0]);
    assert_eq!(free_bending(&eu).curvature, vec![250.0]);
    let eu_tab = load_comma(
        "pressure [psi]\tcurvature [1/m]\n2\t-0,5\n",
        Kind::FreeBending,
    )
    .unwrap();
    assert_eq!(free_bending(&eu_tab).pressure, vec![2.0 * 6894.757]);
    assert_eq!(free_bending(&eu_tab).curvature, vec![-0.5]);

    let (line, col, msg) = csv_err(load_comma(
        "# x\npressure [kPa],curvature [1/m]\n\"1,5\",2\n",
        Kind::FreeBending,
    ));
    assert_eq!((line, col), (2, 0));
    assert!(
        msg.contains("decimal_comma") && msg.contains("`;` or tab"),
        "{msg}"
    );
    // A decimal comma read without the option says which option would help.
    let (_, col, msg) = csv_err(load_str(
        "pressure [kPa];curvature [1/m]\n1,5;2\n",
        Kind::FreeBending,
    ));
    assert_eq!(col, 1);
    assert!(msg.contains("decimal_comma"), "{msg}");
}

#[test]
fn names_are_case_insensitive_in_any_order_and_extra_columns_are_ignored() {
    let d = load_str(
        " Notes ,CURVATURE [1/cm], Trial ,Pressure [MPa]\nhello,1,A,0.5\n\"x, y\",2,B,1\n",
        Kind::FreeBending,
    )
    .unwrap();
    let fb = free_bending(&d);
    assert_eq!(fb.curvature, vec![100.0, 200.0]);
    assert_eq!(fb.pressure, vec![500_000.0, 1_000_000.0]);
    assert_eq!(fb.trial, vec!["A".to_string(), "B".to_string()]);
    assert_eq!(d.trials(), 2);
    let s = d.summary();
    assert!(
        s.contains("2 trials") && s.contains("`A` (1), `B` (1)"),
        "{s}"
    );
    assert_eq!(d.columns.len(), 2);
}

#[test]
fn com_track_groups_interleaved_trials_in_first_appearance_order() {
    let d = load_str(
        "trial,t [s],x [m],y [m]\nB,0,1,1\nA,0,2,2\nB,1,3,3\nA,0.5,4,4\n",
        Kind::ComTrack,
    )
    .unwrap();
    let Data::ComTrack(c) = &d.data else { panic!() };
    assert_eq!(d.trials(), 2);
    assert_eq!(
        d.trial_rows(),
        vec![("B".to_string(), 2), ("A".to_string(), 2)]
    );
    assert_eq!(c.trials[0].label, "B");
    assert_eq!(c.trials[0].t, vec![0.0, 1.0]);
    assert_eq!(c.trials[0].x, vec![1.0, 3.0]);
    assert_eq!(c.trials[0].lines, vec![2, 4]);
    assert_eq!(c.trials[1].label, "A");
    assert_eq!(c.trials[1].y, vec![2.0, 4.0]);
    assert!(c.trials[1].theta.is_none());
}

#[test]
fn speed_sweep_with_voltage_or_pressure() {
    let d = load_str(
        "frequency [Hz],voltage [kV],speed [mm/s],speed_std [mm/s],n\n1,4,2,0.5,3\n2,4.5,3,0,5\n",
        Kind::SpeedSweep,
    )
    .unwrap();
    let Data::SpeedSweep(s) = &d.data else {
        panic!()
    };
    assert_eq!(s.amplitude_kind, Amplitude::Voltage);
    assert_eq!(s.amplitude, vec![4000.0, 4500.0]);
    assert_eq!(s.frequency, vec![1.0, 2.0]);
    assert_close(&s.speed, &[0.002, 0.003]);
    assert_close(s.speed_std.as_deref().unwrap(), &[0.0005, 0.0]);
    assert_eq!(s.n, Some(vec![3.0, 5.0]));
    assert!(d.summary().contains("amplitude: voltage"));

    let d = load_str(
        "Pressure [kPa],frequency [kHz],speed [cm/s]\n20,0.002,1\n",
        Kind::SpeedSweep,
    )
    .unwrap();
    let Data::SpeedSweep(s) = &d.data else {
        panic!()
    };
    assert_eq!(s.amplitude_kind, Amplitude::Pressure);
    assert_eq!(
        (s.amplitude[0], s.frequency[0], s.speed[0]),
        (20_000.0, 2.0, 0.01)
    );
    assert!(s.speed_std.is_none() && s.n.is_none());
}

#[test]
fn empty_or_comment_only_files_have_no_header() {
    for text in ["", "\n\n", "# only\n# comments\n", "#a\n\n   \n"] {
        let (_, col, msg) = csv_err(load_str(text, Kind::FreeBending));
        assert_eq!(col, 0);
        assert!(msg.contains("no header"), "{text:?}: {msg}");
    }
}

#[test]
fn header_only_is_an_error_at_the_header() {
    let (line, col, msg) = csv_err(load_str(
        "# c\npressure [kPa],curvature [1/m]\n\n",
        Kind::FreeBending,
    ));
    assert_eq!((line, col), (2, 0));
    assert!(msg.contains("header only"), "{msg}");
}

#[test]
fn missing_column_lists_the_columns_found() {
    let (line, col, msg) = csv_err(load_str(
        "pressure [kPa],curv [1/m]\n1,2\n",
        Kind::FreeBending,
    ));
    assert_eq!((line, col), (1, 0));
    assert!(msg.contains("`curvature [unit]`"), "{msg}");
    assert!(msg.contains("1/m, 1/cm, 1/mm, rad/m"), "{msg}");
    assert!(msg.contains("`pressure [kPa]`, `curv [1/m]`"), "{msg}");

    let (_, _, msg) = csv_err(load_str(
        "frequency [Hz],speed [m/s]\n1,2\n",
        Kind::SpeedSweep,
    ));
    assert!(
        msg.contains("`voltage [unit]`") && msg.contains("`pressure [unit]`"),
        "{msg}"
    );
}

#[test]
fn duplicate_column_names_both_fields() {
    let (line, col, msg) = csv_err(load_str(
        "pressure [kPa],curvature [1/m],Pressure [Pa]\n1,2,3\n",
        Kind::FreeBending,
    ));
    assert_eq!((line, col), (1, 3));
    assert!(
        msg.contains("duplicate") && msg.contains("fields 1") && msg.contains("and 3"),
        "{msg}"
    );
}

#[test]
fn non_numeric_nan_and_inf_cells_are_quoted() {
    let head = "pressure [kPa],curvature [1/m]\n1,2\n";
    for (cell, what) in [
        ("abc", "not a number"),
        ("NaN", "finite"),
        ("inf", "finite"),
        ("-inf", "finite"),
    ] {
        let (line, col, msg) = csv_err(load_str(&format!("{head}3,{cell}\n"), Kind::FreeBending));
        assert_eq!((line, col), (3, 2), "{cell}");
        assert!(
            msg.contains(&format!("`{cell}`")) && msg.contains(what),
            "{msg}"
        );
        assert!(msg.contains("column `curvature`"), "{msg}");
    }
    let (_, col, msg) = csv_err(load_str(&format!("{head},2\n"), Kind::FreeBending));
    assert_eq!(col, 1);
    assert!(msg.contains("empty cell"), "{msg}");
}

#[test]
fn ragged_row_counts_fields() {
    let (line, col, msg) = csv_err(load_str(
        "pressure [kPa],curvature [1/m]\n1,2\n3,4,5\n",
        Kind::FreeBending,
    ));
    assert_eq!((line, col), (3, 0));
    assert!(msg.contains("found 3 fields, expected 2"), "{msg}");
    let (_, _, msg) = csv_err(load_str(
        "pressure [kPa],curvature [1/m]\n1\n",
        Kind::FreeBending,
    ));
    assert!(msg.contains("found 1 fields, expected 2"), "{msg}");
}

#[test]
fn time_must_increase_within_a_trial() {
    let (line, col, msg) = csv_err(load_str(
        "t [ms],x [m],y [m],trial\n10,0,0,A\n5,0,0,B\n# c\n10,0,0,A\n",
        Kind::ComTrack,
    ));
    assert_eq!((line, col), (5, 1));
    assert!(msg.contains("trial `A`"), "{msg}");
    assert!(
        msg.contains("t = 10 ms here") && msg.contains("t = 10 ms at line 2"),
        "{msg}"
    );
    let (line, _, msg) = csv_err(load_str("t [s],x [m],y [m]\n0\t\n", Kind::ComTrack));
    assert_eq!(line, 2);
    assert!(msg.contains("ragged"), "{msg}");
    let (_, _, msg) = csv_err(load_str(
        "t [s],x [m],y [m]\n1,0,0\n0.5,0,0\n",
        Kind::ComTrack,
    ));
    assert!(
        msg.contains("t = 0.5 s here is not after t = 1 s at line 2"),
        "{msg}"
    );
}

#[test]
fn require_rows_points_at_the_last_data_line() {
    let d = load_str(
        "pressure [kPa],curvature [1/m]\n1,2\n\n3,4\n# end\n\n",
        Kind::FreeBending,
    )
    .unwrap();
    assert!(d.require_rows(2, "a cubic fit").is_ok());
    let (line, col, msg) = csv_err(d.require_rows(4, "a cubic fit").map(|_| d.clone()));
    assert_eq!((line, col), (4, 0));
    assert!(
        msg.contains("a cubic fit needs at least 4 data rows, found 2"),
        "{msg}"
    );
}

#[test]
fn units_are_checked_against_the_column() {
    let (line, col, msg) = csv_err(load_str(
        "curvature [1/m],pressure [mm]\n1,2\n",
        Kind::FreeBending,
    ));
    assert_eq!((line, col), (1, 2));
    assert_eq!(
        msg,
        "column `pressure`: unit `mm` is a length, expected a pressure (Pa, kPa, MPa, bar, psi)"
    );
    let (_, col, msg) = csv_err(load_str(
        "pressure [kpa],curvature [1/m]\n1,2\n",
        Kind::FreeBending,
    ));
    assert_eq!(col, 1);
    assert!(
        msg.contains("unknown unit `kpa`") && msg.contains("Pa, kPa"),
        "{msg}"
    );
    let (_, col, msg) = csv_err(load_str(
        "pressure,curvature [1/m]\n1,2\n",
        Kind::FreeBending,
    ));
    assert_eq!(col, 1);
    assert!(msg.contains("has no unit"), "{msg}");
    let (_, col, msg) = csv_err(load_str(
        "t [s],x [m],y [m],theta [m]\n1,2,3,4\n",
        Kind::ComTrack,
    ));
    assert_eq!(col, 4);
    assert!(msg.contains("expected an angle (deg, °, rad)"), "{msg}");
    let (_, col, msg) = csv_err(load_str(
        "trial [id],span [m],force [N]\n1,2,3\n",
        Kind::ForceSpan,
    ));
    assert_eq!(col, 1);
    assert!(msg.contains("takes no unit"), "{msg}");
}

#[test]
fn n_must_be_a_positive_integer() {
    let head = "frequency [Hz],voltage [V],speed [m/s],n\n1,1,1,2\n";
    for bad in ["0", "2.5", "-1"] {
        let (line, col, msg) = csv_err(load_str(&format!("{head}1,1,1,{bad}\n"), Kind::SpeedSweep));
        assert_eq!((line, col), (3, 4), "{bad}");
        assert!(
            msg.contains(&format!("`{bad}` is not a positive integer")),
            "{msg}"
        );
    }
}

#[test]
fn speed_std_must_not_be_negative() {
    let (line, col, msg) = csv_err(load_str(
        "frequency [Hz],voltage [V],speed [m/s],speed_std [m/s]\n1,1,1,0\n1,1,1,-0.1\n",
        Kind::SpeedSweep,
    ));
    assert_eq!((line, col), (3, 4));
    assert!(
        msg.contains("`-0.1`: expected a standard deviation >= 0"),
        "{msg}"
    );
}

#[test]
fn speed_sweep_needs_exactly_one_amplitude() {
    let (line, col, msg) = csv_err(load_str(
        "frequency [Hz],voltage [V],speed [m/s],pressure [kPa]\n1,1,1,1\n",
        Kind::SpeedSweep,
    ));
    assert_eq!((line, col), (1, 4));
    assert!(
        msg.contains("both `voltage` (field 2) and `pressure` (field 4)"),
        "{msg}"
    );
}

#[test]
fn unreadable_file_is_an_io_error() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.csv");
    match load(&missing, Kind::FreeBending, &LoadOptions::default()) {
        Err(Error::Io { path, .. }) => assert_eq!(path, missing),
        other => panic!("{other:?}"),
    }
}

#[test]
fn invalid_utf8_names_its_line() {
    let bytes = b"pressure [kPa],curvature [1/m]\n1,2\n3,\xff\n";
    let r = load_bytes(
        Path::new("t.csv"),
        bytes,
        Kind::FreeBending,
        &LoadOptions::default(),
    );
    let (line, _, msg) = csv_err(r);
    assert_eq!(line, 3);
    assert!(msg.contains("UTF-8"), "{msg}");
}

#[test]
fn kinds_parse_and_display_by_name() {
    for (k, s) in
        Kind::ALL
            .into_iter()
            .zip(["com-track", "force-span", "free-bending", "speed-sweep"])
    {
        assert_eq!(k.to_string(), s);
        assert_eq!(s.parse::<Kind>().unwrap(), k);
    }
    let e = "free_bending".parse::<Kind>().unwrap_err();
    assert!(e.to_string().contains("free-bending"));
}

#[test]
fn summary_numbers_have_six_significant_digits() {
    assert_eq!(fmt_num(0.0), "0");
    assert_eq!(fmt_num(61.535_700_000_000_006), "61.5357");
    assert_eq!(fmt_num(-3.0), "-3");
    assert_eq!(fmt_num(123_456.7), "123457");
    assert_eq!(fmt_num(1.5e-7), "1.5e-7");
    assert_eq!(fmt_num(2.5e9), "2.5e9");
}

proptest! {
    #[test]
    fn finite_numbers_round_trip_exactly(x in any::<f64>().prop_filter("finite", |x| x.is_finite())) {
        let s = format!("{x}");
        prop_assert_eq!(table::parse_number(&s, false), Ok(x));
        prop_assert_eq!(table::parse_number(&s.replace('.', ","), true), Ok(x));
    }

    #[test]
    fn loaded_values_round_trip_exactly(
        rows in prop::collection::vec((-1e6f64..1e6, -1e3f64..1e3), 1..20),
        comma in any::<bool>(),
    ) {
        let mut text = String::from("# generated\npressure [Pa];curvature [1/m]\n");
        for (p, k) in &rows {
            let line = format!("{p};{k}\n");
            text.push_str(&if comma { line.replace('.', ",") } else { line });
        }
        let opts = LoadOptions { decimal_comma: comma };
        let d = load_bytes(Path::new("p.csv"), text.as_bytes(), Kind::FreeBending, &opts).unwrap();
        let fb = free_bending(&d);
        prop_assert_eq!(&fb.pressure, &rows.iter().map(|r| r.0).collect::<Vec<_>>());
        prop_assert_eq!(&fb.curvature, &rows.iter().map(|r| r.1).collect::<Vec<_>>());
        prop_assert_eq!(&fb.lines, &(3..3 + rows.len()).collect::<Vec<_>>());
    }

    #[test]
    fn garbage_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..300), comma in any::<bool>()) {
        let opts = LoadOptions { decimal_comma: comma };
        for kind in Kind::ALL {
            let _ = load_bytes(Path::new("g.csv"), &bytes, kind, &opts);
        }
    }

    #[test]
    fn csv_like_garbage_never_panics(
        head in prop::sample::select(vec![
            "t [s],x [mm],y [m],trial,theta [deg]",
            "span [mm];force [mN];trial",
            "pressure [kPa]\tcurvature [1/m]",
            "frequency [Hz],speed [m/s],voltage [kV],speed_std [m/s],n",
        ]),
        body in "[0-9a-zA-Z.,;\t#\" \\[\\]\n\r-]{0,200}",
        comma in any::<bool>(),
    ) {
        let text = format!("{head}\n{body}");
        let opts = LoadOptions { decimal_comma: comma };
        for kind in Kind::ALL {
            if let Err(e) = load_bytes(Path::new("g.csv"), text.as_bytes(), kind, &opts) {
                let is_csv = matches!(e, Error::Csv { line, .. } if line >= 1);
                prop_assert!(is_csv, "{e:?}");
            }
        }
    }
}

#[test]
fn speed_sweep_frequency_and_amplitude_are_checked_at_the_cell() {
    let head = "voltage [kV],frequency [Hz],speed [mm/s]\n";
    let (line, col, msg) = csv_err(load_str(
        &format!("{head}5,1,2\n5,-1,2\n"),
        Kind::SpeedSweep,
    ));
    assert_eq!((line, col), (3, 2));
    assert!(msg.contains("`-1`: expected a frequency > 0"), "{msg}");
    let (line, col, msg) = csv_err(load_str(&format!("{head}5,0,2\n"), Kind::SpeedSweep));
    assert_eq!((line, col), (2, 2), "{msg}");
    let (line, col, msg) = csv_err(load_str(&format!("{head}-5,1,2\n"), Kind::SpeedSweep));
    assert_eq!((line, col), (2, 1));
    assert!(msg.contains("a voltage amplitude >= 0"), "{msg}");
    // A speed may be negative: the robot went backwards.
    load_str(&format!("{head}5,1,-2\n0,1,0\n"), Kind::SpeedSweep).unwrap();
}

#[test]
fn an_empty_trial_cell_is_an_error() {
    for (kind, text) in [
        (
            Kind::ForceSpan,
            "trial,span [mm],force [mN]\na,40,1\n,41,2\n",
        ),
        (
            Kind::FreeBending,
            "trial,pressure [kPa],curvature [1/m]\na,0,0\n,1,2\n",
        ),
        (
            Kind::ComTrack,
            "trial,t [s],x [mm],y [mm]\na,0,0,0\na,1,1,0\n,2,2,0\n",
        ),
    ] {
        let (line, col, msg) = csv_err(load_str(text, kind));
        assert_eq!(line, text.lines().count(), "{kind}");
        assert_eq!(col, 1, "{kind}");
        assert!(msg.contains("column `trial`: empty cell"), "{kind}: {msg}");
    }
}

#[test]
fn a_one_row_com_track_trial_is_an_error() {
    let (line, col, msg) = csv_err(load_str(
        "trial,t [s],x [mm],y [mm]\na,0,0,0\nb,0,5,5\na,1,1,0\n",
        Kind::ComTrack,
    ));
    assert_eq!((line, col), (3, 0));
    assert!(msg.contains("trial `b` has one row"), "{msg}");
    let (line, _, msg) = csv_err(load_str("t [s],x [mm],y [mm]\n0,0,0\n", Kind::ComTrack));
    assert_eq!(line, 2);
    assert!(
        msg.contains("the track has one row") && msg.contains("velocity"),
        "{msg}"
    );
}

#[test]
fn exact_duplicate_rows_are_a_warning() {
    let text = "span [mm],force [mN]\n40,1\n41,2\n40,1\n40,1.0\n";
    let d = load_str(text, Kind::ForceSpan).unwrap();
    assert_eq!(d.rows, 4, "a repeated row is still data");
    assert_eq!(d.warnings.len(), 1, "{:?}", d.warnings);
    assert!(
        d.warnings[0].starts_with("t.csv:4:0: row repeats line 2 exactly"),
        "{}",
        d.warnings[0]
    );
    assert!(d
        .summary()
        .contains("  warning: t.csv:4:0: row repeats line 2"));
    let many = format!("span [mm],force [mN]\n{}", "40,1\n".repeat(9));
    let d = load_str(&many, Kind::ForceSpan).unwrap();
    assert_eq!(d.warnings.len(), 6);
    assert!(
        d.warnings[5].contains("3 more rows repeat"),
        "{:?}",
        d.warnings
    );
    assert!(load_str(FORCE_OK, Kind::ForceSpan)
        .unwrap()
        .warnings
        .is_empty());
}

const FORCE_OK: &str = "span [mm],force [mN]\n40,1\n41,2\n";

#[test]
fn long_cells_are_cut_in_messages() {
    let long = "x".repeat(1000);
    let (_, _, msg) = csv_err(load_str(
        &format!("span [mm],force [mN]\n40,{long}\n"),
        Kind::ForceSpan,
    ));
    assert!(msg.len() < 200 && msg.contains('…'), "{msg}");
    let (_, _, msg) = csv_err(load_str(
        &format!("span [{long}],force [mN]\n40,1\n"),
        Kind::ForceSpan,
    ));
    assert!(msg.contains('…') && !msg.contains(&long), "{}", msg.len());
    let (_, _, msg) = csv_err(load_str(
        &format!("trial,t [s],x [mm],y [mm]\n{long},0,0,0\n"),
        Kind::ComTrack,
    ));
    assert!(msg.contains('…') && msg.len() < 300, "{msg}");
}

#[test]
fn excel_sep_line_sets_the_delimiter() {
    let d = load_str("sep=;\nspan [mm];force [mN]\n40;1\n41;2\n", Kind::ForceSpan).unwrap();
    assert_eq!(d.rows, 2);
    // Lines still count the sep line, and a comma delimiter from `sep=` is used although the
    // header would otherwise be sniffed as `;`.
    let (line, col, _) = csv_err(load_str(
        "sep=;\nspan [mm];force [mN]\n40;x\n",
        Kind::ForceSpan,
    ));
    assert_eq!((line, col), (3, 2));
    let d = load_comma(
        "sep=;\r\nspan [mm];force [mN]\r\n40,5;1\r\n",
        Kind::ForceSpan,
    )
    .unwrap();
    match &d.data {
        Data::ForceSpan(f) => assert_close(&f.span, &[0.0405]),
        _ => unreachable!(),
    }
}

#[test]
fn unicode_units_and_near_misses() {
    let d = load_str(
        "t [s],x [µm],y [μm],theta [°]\n0,0,0,0\n1,1000,2000,180\n",
        Kind::ComTrack,
    )
    .unwrap();
    match &d.data {
        Data::ComTrack(c) => {
            assert_close(&c.trials[0].x, &[0.0, 1e-3]);
            assert_close(&c.trials[0].y, &[0.0, 2e-3]);
            let th = c.trials[0].theta.as_ref().unwrap();
            assert!((th[1] - std::f64::consts::PI).abs() < 1e-12);
        }
        _ => unreachable!(),
    }
    load_str("span [um],force [mN]\n40,1\n", Kind::ForceSpan).unwrap();
    let (line, col, msg) = csv_err(load_str(
        "pressure [kpa],curvature [1/m]\n1,1\n",
        Kind::FreeBending,
    ));
    assert_eq!((line, col), (1, 1));
    assert!(
        msg.contains("unknown unit `kpa`") && msg.contains("did you mean `kPa`?"),
        "{msg}"
    );
    let (_, _, msg) = csv_err(load_str(
        "pressure [mPa],curvature [1/m]\n1,1\n",
        Kind::FreeBending,
    ));
    assert!(msg.contains("did you mean `MPa`, `Pa` or `kPa`?"), "{msg}");
}

#[test]
fn com_track_commands_are_split_by_trial_and_start_at_its_first_frame() {
    let text = "# interpolate: linear\ntrial,t [s],x [mm],y [mm],p1 [kPa],note,v2 [kV]\n\
                a,0,0,0,10,x,1\nb,5,0,0,30,y,2\na,1,1,0,20,z,3\nb,6,1,0,40,w,4\n";
    let ds = load_str(text, Kind::ComTrack).unwrap();
    let Data::ComTrack(ct) = &ds.data else {
        panic!()
    };
    let b = ct.trials[1].commands.as_ref().unwrap();
    assert_eq!(b.interpolation, Interpolation::Linear);
    assert_eq!(b.t, vec![0.0, 1.0]);
    assert_eq!(b.lines, vec![4, 6]);
    assert_close(&b.channels[0].values, &[30e3, 40e3]);
    assert_close(&b.channels[1].values, &[2e3, 4e3]);
    // `note` is not a command and is left alone; the commands show up in `check`.
    assert_eq!(b.channels.len(), 2);
    assert!(
        ds.summary().contains("p1 (linear) [kPa]"),
        "{}",
        ds.summary()
    );
    // Without its directive the file is refused: hold and linear give different motions.
    let (line, _, msg) = csv_err(load_str(
        "t [s],x [mm],y [mm],p1 [kPa]\n0,0,0,1\n1,1,0,2\n",
        Kind::ComTrack,
    ));
    assert_eq!(line, 1);
    assert!(msg.contains("# interpolate: hold"), "{msg}");
    // A track without command columns has none.
    let plain = load_str(
        "t [s],x [mm],y [mm],z [mm]\n0,0,0,1\n1,1,0,2\n",
        Kind::ComTrack,
    )
    .unwrap();
    let Data::ComTrack(ct) = &plain.data else {
        panic!()
    };
    assert!(ct.trials[0].commands.is_none());
}

#[test]
fn a_synthetic_file_is_labelled_with_its_seed() {
    let synth = "# SYNTHETIC speed sweep: generated by `sorofit synth snake --seed 5`\n\
                 t [s],x [mm],y [mm]\n0,0,0\n1,1,0\n";
    let ds = load_str(synth, Kind::ComTrack).unwrap();
    assert_eq!(ds.synthetic.as_deref(), Some("synthetic (seed 5)"));
    let plain = load_str(
        "# measured 2026-12-01\nt [s],x [mm],y [mm]\n0,0,0\n1,1,0\n",
        Kind::ComTrack,
    );
    assert_eq!(plain.unwrap().synthetic, None);
}
