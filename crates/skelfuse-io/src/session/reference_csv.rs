//! `reference.csv`: the gold-standard joint angles (e.g. Vicon), session
//! clock, for evaluation only. `time_s` comes first; the four flexion
//! columns are required and found by name; further columns are kept by name
//! so that an evaluation can ask for them.
//!
//! An angle field may be empty or `nan`: optical systems lose markers, and a
//! gap in the gold standard is data, not corruption (both read as NaN, and
//! evaluations skip them). Infinite angles and non-numbers are errors, and
//! `time_s` must be finite and strictly increasing.

use std::collections::BTreeSet;
use std::io::Read;
use std::path::Path;

use super::csv_table::CsvTable;
use super::error::SessionError;

use skelfuse_core::session::reference::*;

/// Reads a reference.csv file.
pub fn read_reference_csv(path: &Path) -> Result<ReferenceAngles, SessionError> {
    let file = super::open_file(path)?;
    read_reference_csv_from_reader(file, path)
}

/// Reads reference.csv text from any reader; `display_name` is the path
/// that errors report.
pub fn read_reference_csv_from_reader<R: Read>(
    reader: R,
    display_name: impl AsRef<Path>,
) -> Result<ReferenceAngles, SessionError> {
    let path = display_name.as_ref();
    let mut table = CsvTable::open(reader, path)?;
    check_header(path, table.header())?;

    let names: Vec<String> = table.header()[1..].to_vec();
    let mut time_s = Vec::new();
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    while table.next_row()? {
        let t = table.time_after(0, time_s.last().copied())?;
        time_s.push(t);
        for (i, column) in values.iter_mut().enumerate() {
            column.push(table.finite_or_gap(i + 1)?);
        }
    }
    if time_s.is_empty() {
        return Err(SessionError::NoRows {
            path: path.to_path_buf(),
        });
    }
    Ok(ReferenceAngles {
        path: path.to_path_buf(),
        time_s,
        columns: names.into_iter().zip(values).collect(),
    })
}

fn check_header(path: &Path, header: &[String]) -> Result<(), SessionError> {
    if header.first().map(String::as_str) != Some("time_s") {
        return Err(SessionError::HeaderMismatch {
            path: path.to_path_buf(),
            detail: format!(
                "column 1 is '{}', expected 'time_s'",
                header.first().map(String::as_str).unwrap_or("")
            ),
            expected: format!("time_s,{}[,...]", REFERENCE_COLUMNS.join(",")),
            found: header.join(","),
        });
    }
    let mut seen = BTreeSet::new();
    for name in header {
        // An empty name could not be asked for; usually a trailing comma.
        if name.is_empty() {
            return Err(SessionError::HeaderMismatch {
                path: path.to_path_buf(),
                detail: "a column has an empty name".into(),
                expected: format!("time_s,{}[,...]", REFERENCE_COLUMNS.join(",")),
                found: header.join(","),
            });
        }
        if !seen.insert(name.as_str()) {
            return Err(SessionError::DuplicateColumn {
                path: path.to_path_buf(),
                column: name.clone(),
            });
        }
    }
    let missing: Vec<String> = REFERENCE_COLUMNS
        .iter()
        .filter(|c| !seen.contains(*c))
        .map(|c| c.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(SessionError::MissingColumns {
            path: path.to_path_buf(),
            columns: missing,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "time_s,right_knee_flexion_deg,left_knee_flexion_deg,right_elbow_flexion_deg,left_elbow_flexion_deg";

    fn read(text: &str) -> Result<ReferenceAngles, SessionError> {
        read_reference_csv_from_reader(text.as_bytes(), "reference.csv")
    }

    fn err(text: &str) -> String {
        read(text).expect_err("should be rejected").to_string()
    }

    #[test]
    fn reads_the_four_angles() {
        let r = read(&format!(
            "{HEAD}\n36.424,1.4,3.8,11.2,12.5\n36.428,1.5,3.9,11.3,12.6\n"
        ))
        .unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r.time_s, vec![36.424, 36.428]);
        assert_eq!(r.column("left_elbow_flexion_deg"), Some(&[12.5, 12.6][..]));
        assert_eq!(r.column("nope"), None);
    }

    #[test]
    fn columns_are_found_by_name_and_extras_kept() {
        let r = read(
            "time_s,left_elbow_flexion_deg,hip_deg,right_knee_flexion_deg,left_knee_flexion_deg,right_elbow_flexion_deg\n0,1,2,3,4,5\n",
        )
        .unwrap();
        assert_eq!(r.column("right_knee_flexion_deg"), Some(&[3.0][..]));
        assert_eq!(r.column("hip_deg"), Some(&[2.0][..]));
        assert_eq!(r.columns.len(), 5);
    }

    #[test]
    fn gaps_are_nan() {
        let r = read(&format!("{HEAD}\n0,,nan,NaN,1\n")).unwrap();
        let k = r.column("right_knee_flexion_deg").unwrap();
        assert!(k[0].is_nan());
        assert!(r.column("right_elbow_flexion_deg").unwrap()[0].is_nan());
        assert_eq!(r.column("left_elbow_flexion_deg"), Some(&[1.0][..]));
    }

    #[test]
    fn missing_required_columns_are_named() {
        let msg = err("time_s,right_knee_flexion_deg,left_knee_flexion_deg\n0,1,2\n");
        assert_eq!(
            msg,
            "reference.csv line 1: missing required column(s) 'right_elbow_flexion_deg', 'left_elbow_flexion_deg'"
        );
    }

    #[test]
    fn time_must_come_first() {
        let msg = err("right_knee_flexion_deg,time_s,left_knee_flexion_deg,right_elbow_flexion_deg,left_elbow_flexion_deg\n1,0,2,3,4\n");
        assert!(
            msg.starts_with("reference.csv line 1: header does not match: column 1 is 'right_knee_flexion_deg', expected 'time_s'"),
            "{msg}"
        );
    }

    #[test]
    fn duplicate_and_empty_column_names_are_rejected() {
        let msg = err(&format!("{HEAD},left_knee_flexion_deg\n0,1,2,3,4,5\n"));
        assert_eq!(
            msg,
            "reference.csv line 1: column 'left_knee_flexion_deg' appears more than once"
        );
        let msg = err(&format!("{HEAD},\n0,1,2,3,4,\n"));
        assert!(msg.contains("a column has an empty name"), "{msg}");
    }

    #[test]
    fn bad_values_name_line_and_column() {
        let msg = err(&format!("{HEAD}\n0,1,2,3,4\n1,1,x,3,4\n"));
        assert_eq!(
            msg,
            "reference.csv line 3, column left_knee_flexion_deg: 'x' is not a number"
        );
        let msg = err(&format!("{HEAD}\n0,1,2,-inf,4\n"));
        assert!(
            msg.starts_with(
                "reference.csv line 2, column right_elbow_flexion_deg: '-inf' is not finite"
            ),
            "{msg}"
        );
    }

    #[test]
    fn time_must_increase() {
        let msg = err(&format!("{HEAD}\n1,1,2,3,4\n1,1,2,3,4\n"));
        assert!(
            msg.starts_with(
                "reference.csv line 3, column time_s: 1 does not come after the previous row's 1"
            ),
            "{msg}"
        );
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..400)) {
            let _ = read_reference_csv_from_reader(bytes.as_slice(), "reference.csv");
        }

        #[test]
        fn arbitrary_rows_never_panic(rows in proptest::collection::vec("[0-9a-z.,\\-\n]{0,40}", 0..8)) {
            let text = format!("{HEAD}\n{}", rows.join("\n"));
            let _ = read_reference_csv_from_reader(text.as_bytes(), "reference.csv");
        }
    }

    #[test]
    fn header_only_is_rejected() {
        assert!(err(&format!("{HEAD}\n")).contains("no data rows"));
    }
}
