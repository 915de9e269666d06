//! Every kind of bad input ends with one `error: FILE: …` line, exit code 1, and no output.

mod common;

use common::{assert_clean_failure, treadmap};
use std::path::Path;

const GOOD_ASCII: &str = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";

fn binary_ply(vertices: u32, faces: u32, header_vertices: u32) -> Vec<u8> {
    let mut bytes = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {header_vertices}\nproperty float x\nproperty float y\n\
property float z\nelement face {faces}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    .into_bytes();
    for i in 0..vertices {
        for c in [i as f32, (i * 2) as f32, 0.5f32] {
            bytes.extend(c.to_le_bytes());
        }
    }
    for f in 0..faces {
        bytes.push(3);
        for i in [0, 1, 2] {
            bytes.extend(((f + i) % vertices).to_le_bytes());
        }
    }
    bytes
}

/// Runs `convert BAD out.ply` on a file with `content` and checks the failure.
fn check_convert(name: &str, content: &[u8], needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(name), content).unwrap();
    let out = treadmap(&["convert", name, "out.ply"], dir.path());
    assert_clean_failure(&out, name, needle);
    assert_no_output(dir.path(), &[name]);
}

fn assert_no_output(dir: &Path, inputs: &[&str]) {
    let left: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !inputs.contains(&n.as_str()))
        .collect();
    assert!(left.is_empty(), "no output expected, found {left:?}");
}

#[test]
fn good_file_converts() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("good.ply"), GOOD_ASCII).unwrap();
    let out = treadmap(&["convert", "good.ply", "out.ply"], dir.path());
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(dir.path().join("out.ply").exists());
}

#[test]
fn truncated_binary_ply() {
    let mut bytes = binary_ply(100, 50, 100);
    bytes.truncate(bytes.len() - 7);
    check_convert("cut.ply", &bytes, "truncated");
}

#[test]
fn header_promises_more_vertices_than_the_file_has() {
    check_convert(
        "lies.ply",
        &binary_ply(10, 0, 1000),
        "truncated: the header promises 1000 vertex",
    );
}

#[test]
fn header_promises_fewer_vertices_than_the_file_has() {
    check_convert(
        "lies.ply",
        &binary_ply(10, 4, 9),
        "element counts do not match the file size",
    );
}

#[test]
fn ascii_header_lies_about_counts() {
    let more = GOOD_ASCII.replace("element vertex 3", "element vertex 4");
    check_convert(
        "more.ply",
        more.as_bytes(),
        "values where the header describes",
    );
    let fewer = GOOD_ASCII.replace("element face 1", "element face 0");
    check_convert("fewer.ply", fewer.as_bytes(), "data after the last element");
}

#[test]
fn unknown_property_type() {
    let text = GOOD_ASCII.replace("property float z", "property float128 z");
    check_convert(
        "type.ply",
        text.as_bytes(),
        "unknown property type `float128`",
    );
}

#[test]
fn face_index_out_of_range() {
    let text = GOOD_ASCII.replace("3 0 1 2", "3 0 1 9");
    check_convert(
        "index.ply",
        text.as_bytes(),
        "face 0 uses vertex 9, but there are only 3 vertices",
    );
    let negative = GOOD_ASCII.replace("3 0 1 2", "3 0 -1 2");
    check_convert("neg.ply", negative.as_bytes(), "uses vertex -1");
    check_convert(
        "index.obj",
        b"v 0 0 0\nv 1 0 0\nf 1 2 3\n",
        "line 3: vertex index 3 refers to no vertex",
    );
}

#[test]
fn nan_and_infinite_coordinates() {
    let nan = GOOD_ASCII.replace("1 0 0\n", "1 nan 0\n");
    check_convert(
        "nan.ply",
        nan.as_bytes(),
        "vertex 1 has a non-finite coordinate",
    );
    let inf = GOOD_ASCII.replace("0 1 0\n", "0 1 inf\n");
    check_convert(
        "inf.ply",
        inf.as_bytes(),
        "vertex 2 has a non-finite coordinate",
    );
    check_convert(
        "nan.xyz",
        b"0 0 0\n1 NaN 2\n",
        "line 2: non-finite coordinate",
    );
    let mut bin = binary_ply(3, 1, 3);
    let at = bin.len() - 13 - 4; // last vertex z
    bin[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    check_convert("nan_bin.ply", &bin, "vertex 2 has a non-finite coordinate");
}

#[test]
fn empty_file() {
    for name in ["empty.ply", "empty.obj", "empty.stl", "empty.xyz"] {
        check_convert(name, b"", "file is empty");
    }
}

#[test]
fn directory_instead_of_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("scan.ply")).unwrap();
    let out = treadmap(&["convert", "scan.ply", "out.ply"], dir.path());
    assert_clean_failure(&out, "scan.ply", "is a directory");
    assert_no_output(dir.path(), &["scan.ply"]);
}

#[test]
fn unreadable_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("locked.ply");
    std::fs::write(&path, GOOD_ASCII).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o000)).unwrap();
    }
    if std::fs::read(&path).is_ok() {
        // Running as root: permissions do not stop reads. A missing file is the unreadable case
        // left to test.
        eprintln!(
            "unreadable_file: running as root, testing a missing file instead of a locked one"
        );
        std::fs::remove_file(&path).unwrap();
        let out = treadmap(&["convert", "locked.ply", "out.ply"], dir.path());
        assert_clean_failure(&out, "locked.ply", "cannot read: No such file");
    } else {
        let out = treadmap(&["convert", "locked.ply", "out.ply"], dir.path());
        assert_clean_failure(&out, "locked.ply", "cannot read: Permission denied");
    }
    assert_no_output(dir.path(), &["locked.ply"]);
}

#[test]
fn not_a_scan_at_all() {
    check_convert("photo.ply", b"\x89PNG\r\n\x1a\n....", "not a PLY file");
    check_convert(
        "bad.stl",
        b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\n",
        "STL",
    );
}

#[test]
fn duplicate_tag_ids() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("tags.csv"),
        "id,x,y,z\n0,1,2,3\n# comment\n\n1,2,3,4\n0,5,6,7\n",
    )
    .unwrap();
    let out = treadmap(&["info", "tags.csv"], dir.path());
    assert_clean_failure(
        &out,
        "tags.csv",
        "line 6: tag id 0 is listed again (first on line 2)",
    );
    let out = treadmap(&["convert", "tags.csv", "out.csv"], dir.path());
    assert_clean_failure(&out, "tags.csv", "listed again");
    assert_no_output(dir.path(), &["tags.csv"]);
}

#[test]
fn non_numeric_tag_id() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("tags.csv"),
        "id,x,y,z,decision_margin\n0,1,2,3,55\nA3,2,3,4,60\n",
    )
    .unwrap();
    let out = treadmap(&["info", "tags.csv"], dir.path());
    assert_clean_failure(
        &out,
        "tags.csv",
        "line 3: tag id `A3` is not a whole number",
    );
}

#[test]
fn output_never_overwrites_input() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scan.ply"), GOOD_ASCII).unwrap();
    let out = treadmap(&["convert", "scan.ply", "./scan.ply"], dir.path());
    assert_clean_failure(&out, "./scan.ply", "would overwrite the input");
    assert_eq!(
        std::fs::read_to_string(dir.path().join("scan.ply")).unwrap(),
        GOOD_ASCII
    );
}

#[test]
fn usage_errors_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    assert_eq!(treadmap(&["convert", "only-one.ply"], dir.path()).code, 2);
    assert_eq!(treadmap(&["no-such-command"], dir.path()).code, 2);
    assert_eq!(
        treadmap(
            &["convert", "a.ply", "b.ply", "--units", "furlong"],
            dir.path()
        )
        .code,
        2
    );
}

#[test]
fn unknown_output_format_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scan.ply"), GOOD_ASCII).unwrap();
    let out = treadmap(&["convert", "scan.ply", "out.dwg"], dir.path());
    assert_clean_failure(&out, "out.dwg", "unknown output type");
    assert_no_output(dir.path(), &["scan.ply"]);
}
