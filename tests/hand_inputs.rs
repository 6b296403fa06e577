//! `hand init`, `hand check` and `hand preview` with inputs a careless user gives: an output
//! that is one of the input URDFs or an existing file, one URDF for both sides, a profile name
//! with quotes (issue 26 items 7, 15 and 17).

mod common;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A copy of the bundled pentad pair (URDFs and meshes) under `dir/hands`.
fn copy_pentad(dir: &Path) -> PathBuf {
    let src = common::root().join("assets/hands/pentad");
    let hands = dir.join("hands");
    std::fs::create_dir_all(hands.join("meshes")).unwrap();
    for sub in ["", "meshes"] {
        for e in std::fs::read_dir(src.join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                std::fs::copy(&p, hands.join(sub).join(p.file_name().unwrap())).unwrap();
            }
        }
    }
    hands
}

/// `bimanus hand <sub> --hands <hands> <rest>`.
fn hand(sub: &str, hands: &Path, rest: &[&OsStr]) -> Output {
    let mut args: Vec<&OsStr> = vec!["hand".as_ref(), sub.as_ref(), "--hands".as_ref(), hands.as_os_str()];
    args.extend_from_slice(rest);
    Command::new(env!("CARGO_BIN_EXE_bimanus")).args(args).output().unwrap()
}

fn init(hands: &Path, output: &Path, extra: &[&str]) -> Output {
    let mut rest: Vec<&OsStr> = vec!["-o".as_ref(), output.as_os_str()];
    rest.extend(extra.iter().map(OsStr::new));
    hand("init", hands, &rest)
}

fn check(hands: &Path, profile: &Path) -> Output {
    hand("check", hands, &["--profile".as_ref(), profile.as_os_str()])
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Issue 26 item 7: `hand init -o` overwrote one of its own input URDFs without asking.
#[test]
fn init_refuses_to_overwrite_an_input_urdf_even_with_force_and_an_existing_file_without_it() {
    let dir = common::temp_dir("hand_inputs", "overwrite");
    let hands = copy_pentad(&dir);
    let urdf = hands.join("pentad_right.urdf");
    let before = std::fs::read(&urdf).unwrap();
    for (output, extra) in [
        (urdf.clone(), &[][..]),
        (hands.join("meshes/../pentad_right.urdf"), &["--force"][..]),
    ] {
        let o = init(&hands, &output, extra);
        let err = stderr(&o);
        assert!(
            !o.status.success() && err.contains("pentad_right.urdf") && err.contains("is an input"),
            "{extra:?}: {err}"
        );
        assert_eq!(std::fs::read(&urdf).unwrap(), before, "{extra:?}: the URDF was changed");
    }
    let profile = dir.join("p.toml");
    std::fs::write(&profile, "mine").unwrap();
    let o = init(&hands, &profile, &[]);
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains("p.toml") && err.contains("already exists") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&profile).unwrap(), "mine");
    let o = init(&hands, &profile, &["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&profile).unwrap().contains("[[c_shapes]]"));
}

/// `hand preview -o` onto the profile or a URDF it reads would destroy that input too.
#[test]
fn preview_refuses_to_overwrite_its_profile_or_urdfs() {
    let dir = common::temp_dir("hand_inputs", "preview");
    let hands = copy_pentad(&dir);
    for victim in ["profile.toml", "pentad_left.urdf"] {
        let path = hands.join(victim);
        let before = std::fs::read(&path).unwrap();
        let o = hand("preview", &hands, &["-o".as_ref(), path.as_os_str()]);
        let err = stderr(&o);
        assert!(!o.status.success() && err.contains("is an input"), "{victim}: {err}");
        assert_eq!(std::fs::read(&path).unwrap(), before, "{victim} was changed");
    }
}

/// Issue 26 item 15: the same URDF for both sides passed `hand init` and `hand check`.
#[test]
fn one_urdf_for_both_sides_is_an_error_unless_allowed() {
    let dir = common::temp_dir("hand_inputs", "same");
    let hands = common::root().join("assets/hands/pentad");
    let profile = dir.join("p.toml");
    let same = ["--right", "pentad_right.urdf", "--left", "pentad_right.urdf"];
    let o = init(&hands, &profile, &same);
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains("same URDF") && err.contains("--allow-same-urdf"),
        "{err}"
    );
    assert!(!profile.exists(), "no profile is written");
    let o = init(&hands, &profile, &[&same[..], &["--allow-same-urdf"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&profile).unwrap();
    assert!(text.contains("allow_same_urdf = true"), "{text}");
    let o = check(&hands, &profile);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && out.contains("0 error(s)") && !out.contains("error both"),
        "allowed: {out}{}",
        stderr(&o)
    );
    std::fs::write(&profile, text.replace("allow_same_urdf = true", "")).unwrap();
    let o = check(&hands, &profile);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        !o.status.success() && out.contains("same URDF") && out.contains("allow_same_urdf = true"),
        "{out}"
    );
}

/// Issue 26 item 17: `--name 'my "best" hand'` wrote a profile `hand check` could not parse.
#[test]
fn a_profile_name_with_quotes_and_backslashes_passes_check() {
    let dir = common::temp_dir("hand_inputs", "name");
    let hands = common::root().join("assets/hands/pentad");
    let profile = dir.join("p.toml");
    let o = init(&hands, &profile, &["--name", "my \"best\" \\ hand"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = check(&hands, &profile);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && out.contains("0 error(s)"), "{out}{}", stderr(&o));
}
