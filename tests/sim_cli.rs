//! `skelfuse simulate`: the command module is compiled here directly (it is
//! wired into the binary by src/cli/mod.rs), run on a BVH file written from
//! the synthetic clip, and, when the binary has the subcommand, through the
//! binary too.

mod sim_support;
#[path = "../src/cli/simulate.rs"]
mod simulate;

use std::process::Command;

use clap::Parser;
use sim_support::{files, shared_mocap, synthetic_bvh, synthetic_clip};
use skelfuse::session::read_session;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: simulate::Args,
}

fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
    Cli::try_parse_from(std::iter::once("simulate").chain(args.iter().copied()))
}

#[test]
fn sim_simulate_writes_a_session_from_a_bvh_file() {
    let tmp = tempfile::tempdir().unwrap();
    let bvh = tmp.path().join("walk.bvh");
    std::fs::write(&bvh, synthetic_bvh(4.0)).unwrap();
    // The reader gives back the clip the tests build.
    let read = skelfuse::mocap::bvh::read_bvh(&bvh).unwrap();
    let built = synthetic_clip(4.0);
    assert_eq!(read.joint_names, built.joint_names);
    for (a, b) in read
        .positions
        .iter()
        .flatten()
        .zip(built.positions.iter().flatten())
    {
        assert!((a - b).norm() < 1e-5, "{a} vs {b}");
    }
    let out = tmp.path().join("walk");
    let cli = parse(&[
        "--motion",
        bvh.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--seed",
        "3",
        "--preset",
        "clean",
        "--duration",
        "6",
    ])
    .unwrap();
    simulate::run(cli.args).unwrap();
    let session = read_session(&out).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(session.imus.len(), 9);
    assert!(tmp.path().join("walk.truth/truth.json").is_file());
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("walk.truth/truth.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["preset"], "clean");
    assert_eq!(json["seed"], 3);
    assert_eq!(json["name"], "walk");
}

#[test]
fn sim_bad_arguments_are_refused() {
    assert!(parse(&["--motion", "a.bvh", "--out", "x", "--preset", "wild"]).is_err());
    assert!(parse(&["--out", "x"]).is_err());
    let tmp = tempfile::tempdir().unwrap();
    let amc = tmp.path().join("01_01.amc");
    std::fs::write(&amc, ":FULLY-SPECIFIED\n:DEGREES\n").unwrap();
    let cli = parse(&["--motion", amc.to_str().unwrap(), "--out", "x"]).unwrap();
    let err = simulate::run(cli.args).unwrap_err().to_string();
    assert!(err.contains("--asf"), "{err}");
    let cli = parse(&[
        "--motion",
        tmp.path().join("missing.bvh").to_str().unwrap(),
        "--out",
        "x",
    ])
    .unwrap();
    let err = format!("{:#}", simulate::run(cli.args).unwrap_err());
    assert!(err.contains("missing.bvh"), "{err}");
    let bvh = tmp.path().join("walk.bvh");
    std::fs::write(&bvh, synthetic_bvh(4.0)).unwrap();
    let cli = parse(&[
        "--motion",
        bvh.to_str().unwrap(),
        "--out",
        "x",
        "--duration=-1",
    ])
    .unwrap();
    let err = format!("{:#}", simulate::run(cli.args).unwrap_err());
    assert!(err.contains("duration"), "{err}");
}

#[test]
fn sim_simulate_reads_asf_amc_with_asf() {
    let Some(mocap) = shared_mocap() else {
        skelfuse::session::skip_without_shared(
            "../shared/data/mocap/cmu not found (set SKELFUSE_SHARED)",
        );
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("kick");
    let cli = parse(&[
        "--motion",
        mocap.join("11_01.amc").to_str().unwrap(),
        "--asf",
        mocap.join("11.asf").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--duration",
        "6",
    ])
    .unwrap();
    simulate::run(cli.args).unwrap();
    let session = read_session(&out).unwrap();
    assert!(session.kinect.len() > 400);
}

/// Through the binary, once src/cli/mod.rs has the subcommand: the same
/// bytes as the library.
#[test]
fn sim_the_binary_subcommand_writes_what_the_library_writes() {
    let help = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(["simulate", "--help"])
        .output()
        .unwrap();
    assert!(help.status.success(), "skelfuse simulate --help failed");
    let tmp = tempfile::tempdir().unwrap();
    let bvh = tmp.path().join("walk.bvh");
    std::fs::write(&bvh, synthetic_bvh(4.0)).unwrap();
    let via_bin = tmp.path().join("bin/walk");
    let run = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .arg("simulate")
        .arg("--motion")
        .arg(&bvh)
        .arg("--out")
        .arg(&via_bin)
        .args(["--seed", "5", "--duration", "6"])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let via_lib = tmp.path().join("lib/walk");
    let cli = parse(&[
        "--motion",
        bvh.to_str().unwrap(),
        "--out",
        via_lib.to_str().unwrap(),
        "--seed",
        "5",
        "--duration",
        "6",
    ])
    .unwrap();
    simulate::run(cli.args).unwrap();
    assert_eq!(files(&via_bin), files(&via_lib));
}
