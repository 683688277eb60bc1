//! The HDF5 writer: units from names, the checks on a table, atomic writes.

use geardyn::integrate::Record;
use geardyn_h5::{units, write_response, write_table, Column, Table};

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("geardyn-h5-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn units_of_the_response_channels() {
    let expected = [
        ("t_s", "s"),
        ("x_p_m", "m"),
        ("phi_p_rad", "rad"),
        ("vx_p_m_s", "m/s"),
        ("wphi_p_rad_s", "rad/s"),
        ("dte_m", "m"),
        ("mesh_force_n", "N"),
        ("k_mesh_n_per_m", "N/m"),
        ("contact", "1"),
        ("centre_distance_m", "m"),
        ("pressure_angle_rad", "rad"),
        ("half_backlash_m", "m"),
    ];
    for (name, unit) in expected {
        assert!(Record::CHANNELS.contains(&name), "{name}");
        assert_eq!(units(name), unit, "{name}");
    }
    for name in Record::CHANNELS {
        let u = units(name);
        assert!(
            ["s", "m", "rad", "m/s", "rad/s", "N", "N/m", "1"].contains(&u),
            "{name}: {u}"
        );
    }
    assert_eq!(units("torques_n_m"), "N m");
    assert_eq!(units("inertias_kg_m2"), "kg m^2");
    assert_eq!(units("dynamic_factor"), "1");
    // A bare suffix is a name, not a unit.
    assert_eq!(units("m"), "1");
}

#[test]
fn writes_an_hdf5_file_in_place_of_the_old_one() {
    let dir = temp_dir("write");
    let path = dir.join("r.h5");
    std::fs::write(&path, b"old").unwrap();
    let t = [0.0, 0.5, 1.0];
    let y = [1.0, -2.0, 3.5];
    write_response(
        &path,
        &[("t_s", &t), ("y_p_m", &y)],
        "a = 1\n",
        "{\"b\": 2}",
    )
    .unwrap();
    let bytes = std::fs::read(&path).unwrap();
    // The HDF5 signature, and the values' bytes in the file.
    assert_eq!(&bytes[..8], b"\x89HDF\r\n\x1a\n");
    let raw: Vec<u8> = y.iter().flat_map(|v| v.to_le_bytes()).collect();
    assert!(bytes.windows(raw.len()).any(|w| w == raw));
    // No temporary file left behind.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("r.h5")]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn refuses_bad_tables_naming_the_file() {
    let dir = temp_dir("bad");
    let path = dir.join("bad.h5");
    let a = [1.0, 2.0];
    let b = [1.0];
    let cases: Vec<(Table, &str)> = vec![
        (
            Table {
                columns: vec![("a_m", Column::F64(&a)), ("b_m", Column::F64(&b))],
                ..Table::default()
            },
            "all columns need the same length",
        ),
        (
            Table {
                columns: vec![("a_m", Column::F64(&a)), ("a_m", Column::F64(&a))],
                ..Table::default()
            },
            "appears twice",
        ),
        (
            Table {
                columns: vec![("a/m", Column::F64(&a))],
                ..Table::default()
            },
            "not a valid HDF5 dataset name",
        ),
        (
            Table {
                columns: vec![("a_m", Column::F64(&a))],
                scale: Some("t_s"),
                ..Table::default()
            },
            "no such column",
        ),
    ];
    for (table, message) in cases {
        match write_table(&path, &table) {
            Err(geardyn::Error::Io { path: p, reason }) => {
                assert_eq!(p, path.display().to_string());
                assert!(reason.contains(message), "{reason}");
            }
            other => panic!("{other:?}"),
        }
    }
    assert!(!path.exists());
    let missing = dir.join("no/such/folder/x.h5");
    match write_table(&missing, &Table::default()) {
        Err(geardyn::Error::Io { .. }) => {}
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
