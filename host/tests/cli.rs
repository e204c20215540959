//! The command line's contract: exact CSV header, exit code 2 with a message naming the problem, no partial output.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{TINY_SCENARIO, railgreen};

fn tmp(name: &str) -> PathBuf {
    common::scratch("cli", name)
}

#[test]
fn receptance_csv_has_the_documented_header_and_rows() {
    let out = tmp("r.csv");
    let st = railgreen()
        .args([
            "receptance",
            "--track",
            "paper",
            "--f-min",
            "10",
            "--f-max",
            "20",
        ])
        .args(["--df", "5", "--distances", "0,0.6", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "frequency_hz,distance_m,source_m,re_m_per_n,im_m_per_n,abs_m_per_n"
    );
    assert_eq!(lines.count(), 3 * 2);
}

/// The `paper` preset in the track file schema (`track-info --toml`).
fn paper_toml() -> String {
    let o = railgreen()
        .args(["track-info", "--track", "paper", "--toml"])
        .output()
        .unwrap();
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn negative_stiffness_exits_2_naming_the_field_and_writes_nothing() {
    let toml = tmp("bad.toml");
    let text = paper_toml().replace("kr = 280000000.0", "kr = -3e8");
    std::fs::write(&toml, text).unwrap();
    let out = tmp("never.csv");
    let o = railgreen()
        .args(["receptance", "--track"])
        .arg(&toml)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(
        err.contains("support.pad.kr: must be > 0, got -3e8"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn corrupt_table_exits_2() {
    let f = tmp("corrupt.rgt");
    std::fs::write(&f, b"RAILGRN\0 not really a table").unwrap();
    let o = railgreen()
        .args(["inspect", "--table"])
        .arg(&f)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8(o.stderr)
            .unwrap()
            .contains("not a valid railgreen table")
    );
    let o = railgreen()
        .args(["inspect", "--table"])
        .arg(tmp("missing.rgt"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn time_step_longer_than_a_bay_per_step_is_rejected() {
    let out = tmp("never.rgt");
    let o = railgreen()
        .args([
            "precompute",
            "--speed",
            "80",
            "--loads",
            "0",
            "--dt",
            "0.01",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8(o.stderr).unwrap().contains("dt"));
    assert!(!out.exists());
}

/// A small table of the small scenario at 20 m/s: built in well under a second.
fn tiny_table(name: &str) -> PathBuf {
    let out = tmp(name);
    let o = railgreen()
        .args(["precompute", "--speed", "20"])
        .args(TINY_SCENARIO)
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// Run `railgreen` with the space-separated `args` (the test paths have no spaces),
/// expect exit code 2 and a stderr in the one error style containing `needle`.
fn fails_with(args: &str, needle: &str) {
    let args: Vec<&str> = args.split(' ').collect();
    let o = railgreen().args(&args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.starts_with("railgreen: error: "), "{err}");
    assert!(err.contains(needle), "{args:?}: `{needle}` not in {err}");
}

#[test]
fn output_onto_one_of_the_inputs_is_refused_and_the_input_survives() {
    let track = tmp("own_input.toml");
    let paper = paper_toml();
    std::fs::write(&track, &paper).unwrap();
    fails_with(
        &format!(
            "receptance --track {} --df 100 --out {}",
            track.display(),
            track.display()
        ),
        "--out",
    );
    fails_with(
        &format!(
            "receptance --track {} --df 100 --out x.csv --plot {}",
            track.display(),
            track.display()
        ),
        "same file as the input --track",
    );
    assert_eq!(std::fs::read_to_string(&track).unwrap(), paper);

    let scenario = tmp("own_input_scenario.toml");
    let text = "speed = 20.0\nloads = [0.0]\nfrequency_hz = 1067.0\nsamples_per_period = 16.0\nphases = 2\nmemory = 0.002\npoints_per_bay = 8\n";
    std::fs::write(&scenario, text).unwrap();
    fails_with(
        &format!(
            "precompute --scenario {} --quiet --out {}",
            scenario.display(),
            scenario.display()
        ),
        "same file as the input --scenario",
    );
    fails_with(
        &format!(
            "precompute --track {} --scenario {} --quiet --out {}",
            track.display(),
            scenario.display(),
            track.display()
        ),
        "same file as the input --track",
    );
    assert_eq!(std::fs::read_to_string(&scenario).unwrap(), text);
    assert_eq!(std::fs::read_to_string(&track).unwrap(), paper);

    let table = tiny_table("own_input.rgt");
    let bytes = std::fs::read(&table).unwrap();
    fails_with(
        &format!(
            "simulate --table {} --load constant:1 --duration 0.001 --out {}",
            table.display(),
            table.display()
        ),
        "same file as the input --table",
    );
    let loads = tmp("own_input_loads.csv");
    std::fs::write(&loads, "time_s,load_n\n0,1\n1,1\n").unwrap();
    let spec = format!("csv:{}", loads.display());
    fails_with(
        &format!(
            "simulate --table {} --load {} --duration 0.001 --out {}",
            table.display(),
            spec,
            loads.display()
        ),
        "same file as the input --load",
    );
    assert_eq!(std::fs::read(&table).unwrap(), bytes);
    assert_eq!(
        std::fs::read_to_string(&loads).unwrap(),
        "time_s,load_n\n0,1\n1,1\n"
    );
}

#[cfg(unix)]
#[test]
fn special_files_are_written_into_not_replaced() {
    use std::os::unix::fs::FileTypeExt;
    let fifo = tmp("out.fifo");
    let _ = std::fs::remove_file(&fifo);
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
    };
    let small_receptance = |out: &std::path::Path| {
        railgreen()
            .args(["receptance", "--f-min", "10", "--f-max", "20", "--df", "10"])
            .args(["--distances", "0", "--out"])
            .arg(out)
            .output()
            .unwrap()
    };
    let o = small_receptance(&fifo);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ft = std::fs::symlink_metadata(&fifo).unwrap().file_type();
    assert!(ft.is_fifo(), "the FIFO was replaced by {ft:?}");
    let text = reader.join().unwrap();
    assert!(text.starts_with("frequency_hz,distance_m"), "{text}");
    assert_eq!(text.lines().count(), 3);

    // A symbolic link stays a link; the file it names gets the output.
    let target = tmp("link_target.csv");
    let link = tmp("link.csv");
    std::fs::write(&target, "old").unwrap();
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let o = small_receptance(&link);
    assert!(o.status.success());
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::read_to_string(&target)
            .unwrap()
            .starts_with("frequency_hz")
    );

    // A directory is refused before any work.
    let dir = tmp("out_dir.csv");
    std::fs::create_dir_all(&dir).unwrap();
    fails_with(
        &format!("receptance --out {}", dir.display()),
        "is a directory",
    );
}

/// `load_n` of each load index in a `simulate` CSV.
fn loads_by_index(csv: &std::path::Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut by: Vec<Vec<f64>> = vec![Vec::new(); 2];
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        by[f[2].parse::<usize>().unwrap()].push(f[3].parse().unwrap());
    }
    by
}

#[test]
fn csv_with_one_column_per_load_is_used_column_by_column() {
    let table = tiny_table("two_col.rgt");
    let out = tmp("two_col_out.csv");
    let run = |csv: &str, name: &str| {
        let f = tmp(name);
        std::fs::write(&f, csv).unwrap();
        railgreen()
            .args(["simulate", "--table"])
            .arg(&table)
            .arg(format!("--load=csv:{}", f.display()))
            .args(["--duration", "0.001", "--out"])
            .arg(&out)
            .output()
            .unwrap()
    };
    // Columns named per load, in either order.
    for (csv, name) in [
        (
            "time_s,load_0_n,load_1_n\n0,10,-20\n1,10,-20\n",
            "two_col.csv",
        ),
        (
            "time_s,load_1_n,load_0_n\n0,-20,10\n1,-20,10\n",
            "two_col_swapped.csv",
        ),
    ] {
        let o = run(csv, name);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let by = loads_by_index(&out);
        assert!(
            by[0].iter().all(|&p| p == 10.0),
            "{csv}: load 0 {:?}",
            by[0]
        );
        assert!(
            by[1].iter().all(|&p| p == -20.0),
            "{csv}: load 1 {:?}",
            by[1]
        );
    }
    // One column: the same history for both.
    let o = run("time_s,load_n\n0,7\n1,7\n", "one_col.csv");
    assert!(o.status.success());
    assert!(loads_by_index(&out).iter().flatten().all(|&p| p == 7.0));
    // Three columns for two loads, or columns not named per load: errors naming what is wrong.
    std::fs::remove_file(&out).unwrap();
    let o = run(
        "time_s,load_0_n,load_1_n,load_2_n\n0,1,2,3\n1,1,2,3\n",
        "three_col.csv",
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("3 load columns") && err.contains("2 load(s)"),
        "{err}"
    );
    let o = run("time_s,front,rear\n0,1,2\n1,1,2\n", "unnamed_cols.csv");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no column `load_0_n`"), "{err}");
    assert!(!out.exists());
}

#[test]
fn reference_frequency_at_or_above_nyquist_is_rejected_naming_the_flags() {
    let out = tmp("nyquist.rgt");
    let with = |extra: &str| {
        format!(
            "precompute --speed 20 --loads 0 --quiet --out {} {extra}",
            out.display()
        )
    };
    fails_with(&with("--samples-per-period 1"), "Nyquist");
    fails_with(&with("--samples-per-period 1"), "`--samples-per-period`");
    fails_with(&with("--dt 0.0074"), "`--dt` = 7.4000e-3 s");
    fails_with(&with("--dt 0.0074"), "--frequency");
    assert!(!out.exists());
    // Below 8 steps per period: built, with a warning.
    let o = railgreen()
        .args(with("--samples-per-period 4 --phases 2").split(' '))
        .args(["--memory", "0.002", "--points-per-bay", "8"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("railgreen: warning: ") && err.contains("4.000 steps per period"),
        "{err}"
    );
}

#[test]
fn dt_together_with_samples_per_period_is_a_conflict() {
    let out = tmp("conflict.rgt");
    fails_with(
        &format!(
            "precompute --speed 20 --loads 0 --dt 1e-4 --frequency 1067 --samples-per-period 16 \
             --phases 1 --memory 0.001 --points-per-bay 8 --quiet --out {}",
            out.display()
        ),
        "--dt 1e-4 and --samples-per-period 16 both set the time step",
    );
    assert!(!out.exists());
    let scenario = tmp("conflict_scenario.toml");
    std::fs::write(
        &scenario,
        "speed = 20.0\nloads = [0.0]\ndt = 1e-4\nfrequency_hz = 1067.0\nsamples_per_period = 16.0\n",
    )
    .unwrap();
    fails_with(
        &format!(
            "precompute --scenario {} --out {}",
            scenario.display(),
            out.display()
        ),
        "dt: 1e-4 conflicts with `samples_per_period` = 16",
    );
    assert!(!out.exists());
}

/// Entries of `dir`, sorted.
fn entries(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn compare_and_demo_whose_last_output_cannot_be_written_leave_nothing() {
    let dir = tmp("compare_partial");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("metrics.json")).unwrap();
    fails_with(
        &format!(
            "compare --speed 20 --loads 0 --samples-per-period 16 --phases 2 --memory 0.002 --points-per-bay 8 --against direct --reference-memory 0.002 --duration 0.003 --quiet --out {}",
            dir.display()
        ),
        "metrics.json: is a directory",
    );
    assert_eq!(entries(&dir), vec!["metrics.json".to_string()]);

    let dir = tmp("demo_partial");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("summary.json")).unwrap();
    fails_with(
        &format!("demo --quick --quiet --out {}", dir.display()),
        "summary.json: is a directory",
    );
    assert_eq!(entries(&dir), vec!["summary.json".to_string()]);
}

#[cfg(unix)]
#[test]
fn outputs_get_mode_0666_less_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    let bin = env!("CARGO_BIN_EXE_railgreen");
    for (umask, mode) in [("022", 0o644), ("027", 0o640), ("077", 0o600)] {
        let csv = tmp(&format!("umask_{umask}.csv"));
        let png = tmp(&format!("umask_{umask}.png"));
        let table = tmp(&format!("umask_{umask}.rgt"));
        let _ = (std::fs::remove_file(&csv), std::fs::remove_file(&png));
        let script = format!(
            "umask {umask} && \"$0\" receptance --df 1000 --distances 0 --out \"$1\" --plot \"$2\" && \
             \"$0\" precompute --speed 20 --loads 0 --samples-per-period 16 --phases 1 \
             --memory 0.001 --points-per-bay 8 --quiet --out \"$3\""
        );
        let o = Command::new("sh")
            .args(["-c", &script, bin])
            .args([&csv, &png, &table])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for f in [&csv, &png, &table] {
            let m = std::fs::metadata(f).unwrap().permissions().mode() & 0o777;
            assert_eq!(m, mode, "umask {umask}: {} has mode {m:o}", f.display());
        }
    }
}

#[test]
fn layer_loss_factors_are_read_and_printed_by_track_info() {
    let text = paper_toml()
        .replace("[support.pad]\n", "[support.pad]\neta = 0.25\n")
        .replace("[support.ballast]\n", "[support.ballast]\neta = 1.0\n");
    let f = tmp("layer_eta.toml");
    std::fs::write(&f, &text).unwrap();
    let o = railgreen()
        .args(["track-info", "--toml", "--track"])
        .arg(&f)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed = String::from_utf8(o.stdout).unwrap();
    let pad = printed.split("[support.pad]").nth(1).unwrap();
    assert!(
        pad.split('[').next().unwrap().contains("eta = 0.25"),
        "{printed}"
    );
    let ballast = printed.split("[support.ballast]").nth(1).unwrap();
    assert!(
        ballast.split('[').next().unwrap().contains("eta = 1.0"),
        "{printed}"
    );
    let bad = text.replace("eta = 1.0", "eta = 3.0");
    std::fs::write(&f, bad).unwrap();
    fails_with(
        &format!("track-info --track {}", f.display()),
        "support.ballast.eta: must be in [0, 2]",
    );
}

#[test]
fn usage_and_toml_errors_say_where_in_one_style() {
    // clap's usage errors: the same prefix and exit code as every other error.
    fails_with("receptance --bogus 1", "unexpected argument '--bogus'");
    fails_with("precompute --speed x --out a", "--speed");
    // A TOML error names the file, the line and the key.
    let text = paper_toml();
    let line = text.lines().position(|l| l.starts_with("kr = ")).unwrap() + 2;
    let f = tmp("duplicate.toml");
    std::fs::write(
        &f,
        text.replace("kr = 280000000.0", "kr = 280000000.0\nkr = 1.0"),
    )
    .unwrap();
    let o = railgreen()
        .args(["track-info", "--track"])
        .arg(&f)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    for want in [
        f.display().to_string(),
        format!("line {line}, column 1"),
        "key `support.pad.kr`: duplicate key".into(),
    ] {
        assert!(err.contains(&want), "`{want}` not in {err}");
    }
    // Every scenario default is in the help of the commands that build tables.
    for cmd in ["precompute", "compare"] {
        let o = railgreen().args([cmd, "--help"]).output().unwrap();
        assert!(o.status.success());
        let help = String::from_utf8(o.stdout).unwrap();
        for want in [
            "[default: 1067",
            "[default: 32",
            "[default: 1e-3",
            "[default: f32",
            "[default: 64",
            "[default: the fewest",
            "[default: the shortest",
        ] {
            assert!(help.contains(want), "{cmd} --help lacks `{want}`:\n{help}");
        }
    }
}

#[test]
fn compare_takes_negative_load_positions() {
    let dir = tmp("compare_negative");
    let args = "compare --speed 20 --loads -1.8,0 --samples-per-period 16 --phases 4 --memory \
                0.005 --reference-memory 0.005 --points-per-bay 16 --fe-elements-per-bay 4 --duration 0.01 --quiet --out";
    let o = railgreen()
        .args(args.split_whitespace())
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        entries(&dir),
        vec!["compare.csv".to_string(), "metrics.json".into()]
    );
}

#[test]
fn requests_beyond_the_memory_or_time_limits_are_refused_up_front() {
    let r = tmp("huge.csv");
    let r = r.to_str().unwrap();
    let x = tmp("huge.rgt");
    let x = x.to_str().unwrap();
    let start = std::time::Instant::now();
    for (args, needle) in [
        (format!("receptance --df 1e-9 --out {r}"), "raise --df"),
        (
            format!("receptance --method direct --bays 100000 --out {r}"),
            "--bays",
        ),
        (
            format!("precompute --speed 20 --loads 0 --memory 1e6 --out {x}"),
            "memory probes",
        ),
        (
            format!("precompute --speed 20 --loads 0 --frequency 1e9 --out {x}"),
            "Green's matrices",
        ),
        (
            format!("precompute --speed 20 --loads 0 --dt 1e-7 --out {x}"),
            "--max-memory",
        ),
        (
            format!("decay-rate --lines-per-band 1000000 --out {r}"),
            "--lines-per-band",
        ),
        (
            format!("compare --speed 20 --loads 0 --fe-elements-per-bay 100000 --out {r}.d"),
            "FE run",
        ),
        (
            format!("compare --speed 20 --loads 0 --phases 4096 --duration 0 --out {r}.d"),
            "--duration",
        ),
        // A limit the user sets is the one applied.
        (
            format!("--max-memory 1k receptance --out {r}"),
            "limits 1.0 kB",
        ),
    ] {
        fails_with(&args, needle);
    }
    // Refused before any expensive work.
    assert!(
        start.elapsed().as_secs_f64() < 30.0,
        "{:?}",
        start.elapsed()
    );
    assert!(!std::path::Path::new(x).exists() && !std::path::Path::new(r).exists());
}

#[test]
fn a_bay_too_long_for_the_waves_is_refused_not_iterated_forever() {
    let toml = paper_toml().replace("d = 0.6", "d = 10000.0");
    let path = tmp("long_bay.toml");
    std::fs::write(&path, toml).unwrap();
    let p = path.to_str().unwrap();
    let start = std::time::Instant::now();
    fails_with(&format!("track-info --track {p}"), "support.d");
    assert!(start.elapsed().as_secs_f64() < 30.0);
}

/// stderr of a run that must succeed.
fn warnings_of(args: &[&str]) -> String {
    let o = railgreen().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{args:?}: {err}");
    err
}

#[test]
fn physics_sanity_warnings_and_refusals() {
    let x = tmp("sanity.rgt");
    let x = x.to_str().unwrap();
    let quick = [
        "--memory",
        "0.01",
        "--phases",
        "2",
        "--points-per-bay",
        "8",
        "--quiet",
    ];
    // Faster than shear waves in the rail: refused.
    fails_with(
        &format!("precompute --speed 4000 --loads 0 --out {x}"),
        "--speed: 4000 m/s is at or above the rail's shear-wave speed",
    );
    // Half the critical speed or more, and two loads in one place: warned.
    let mut args = vec!["precompute", "--speed", "400", "--loads", "0,0", "--out", x];
    args.extend(quick);
    let err = warnings_of(&args);
    assert!(err.contains("critical speed"), "{err}");
    assert!(err.contains("stand at the same position"), "{err}");
    // An accuracy the given memory and phases cannot reach: warned, stored as it is.
    let mut args = vec!["precompute", "--speed", "20", "--loads", "0", "--accuracy"];
    args.extend(["1e-4", "--out", x]);
    args.extend(quick);
    let err = warnings_of(&args);
    assert!(err.contains("is above the accuracy asked for"), "{err}");
    // The direct method on too few bays: says how far it is from converged.
    let r = tmp("direct4.csv");
    let err = warnings_of(&[
        "receptance",
        "--method",
        "direct",
        "--bays",
        "4",
        "--df",
        "100",
        "--out",
        r.to_str().unwrap(),
    ]);
    assert!(err.contains("not converged in --bays"), "{err}");
    // Absurd loads are refused, not run to infinity.
    let t = tiny_table("sanity_tiny.rgt");
    let out = tmp("sanity.csv");
    fails_with(
        &format!(
            "simulate --table {} --load constant:1e39 --duration 0.001 --out {}",
            t.display(),
            out.display()
        ),
        "outside what a linear track model means",
    );
    assert!(!out.exists());
}

#[test]
fn absurd_track_magnitudes_are_refused_naming_the_field() {
    let toml = paper_toml();
    for (from, to, field) in [
        ("kappa = ", "kappa = 5.0 #", "rail.kappa"),
        ("h = ", "h = 100.0 #", "rail.h"),
        ("kr = ", "kr = 1e30 #", "support.pad.kr"),
    ] {
        let line = toml.lines().find(|l| l.starts_with(from)).unwrap();
        let bad = toml.replace(line, &line.replacen(from, to, 1));
        let path = tmp(&format!("absurd_{field}.toml"));
        std::fs::write(&path, bad).unwrap();
        fails_with(&format!("track-info --track {}", path.display()), field);
    }
}

#[test]
fn interact_writes_the_documented_columns_and_reports_contact() {
    let table = tiny_table("interact.rgt");
    let out = tmp("interact.csv");
    let o = railgreen()
        .args(["interact", "--table"])
        .arg(&table)
        .args(["--roughness", "dip:depth=2e-4,length=0.3,at=0.5"])
        .args(["--duration", "0.05", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = String::from_utf8_lossy(&o.stdout);
    assert!(
        summary.contains("wheel 0: static load 75.0 kN"),
        "{summary}"
    );
    assert!(
        summary.contains("wheel 1: in contact throughout"),
        "{summary}"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "time_s,wheel,position_m,roughness_m,contact_force_n,wheel_displacement_m,\
         wheel_acceleration_m_per_s2,rail_displacement_m,in_contact"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // t = 0 .. 0.05 s inclusive, two wheels per step; the dip unloads wheel 0 under it.
    let dt = 1.0 / (16.0 * 1067.0);
    assert_eq!(rows.len(), 2 * ((0.05 / dt) as usize + 1));
    assert_eq!((rows[0][4], rows[1][4]), (75e3, 75e3));
    let under_dip = rows
        .iter()
        .filter(|r| r[1] == 0.0 && (0.5..0.65).contains(&r[2]))
        .fold(f64::INFINITY, |m, r| m.min(r[4]));
    assert!(under_dip < 74e3, "{under_dip}");

    // A dip deep enough lifts the wheel off: the summary says so.
    let o = railgreen()
        .args(["interact", "--table"])
        .arg(&table)
        .args(["--roughness", "dip:depth=3e-3,length=0.1,at=0.5"])
        .args(["--duration", "0.05", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("wheel 0: LOSS OF CONTACT"));
}

#[test]
fn interact_bad_input_names_the_problem_and_writes_nothing() {
    let table = tiny_table("interact_bad.rgt");
    let t = table.display();
    let out = tmp("interact_bad.csv");
    let o = out.display();
    let one_wheel = tmp("one_wheel.toml");
    std::fs::write(
        &one_wheel,
        "[[wheel]]\nunsprung_mass_kg = 600.0\nstatic_load_n = 7.5e4\nhertz_n_per_m1_5 = 9e10\n",
    )
    .unwrap();
    let short = tmp("short_profile.csv");
    std::fs::write(&short, "position_m,roughness_m\n0,0\n0.5,1e-5\n").unwrap();
    let base = format!("interact --table {t} --duration 0.05 --out {o}");
    let cases = [
        (format!("{base} --roughness wavy:1"), "unknown kind `wavy`"),
        (
            format!("{base} --roughness dip:depth=1e-4,length=0,at=1"),
            "length must be > 0",
        ),
        (
            format!(
                "{base} --roughness harmonic:wavelength=0.1,amplitude=1e-5 --wheels {}",
                one_wheel.display()
            ),
            "1 [[wheel]] table(s) for a table of 2 load(s)",
        ),
        (
            format!("{base} --roughness csv:{}", short.display()),
            "covers 0 ..= 0.5 m",
        ),
        (
            format!("{base} --roughness csv:/nonexistent/r.csv"),
            "/nonexistent/r.csv",
        ),
        (
            format!(
                "interact --table /nonexistent.rgt --duration 0.05 --out {o} --roughness dip:depth=1e-4,length=0.3,at=1"
            ),
            "/nonexistent.rgt",
        ),
        (
            format!(
                "interact --table {t} --duration 0.05 --out {t} --roughness dip:depth=1e-4,length=0.3,at=1"
            ),
            "--table",
        ),
        (
            format!(
                "{base} --roughness harmonic:wavelength=0.1,amplitude=1e-5 --wheels /nonexistent.toml"
            ),
            "neither `default` nor a readable file",
        ),
    ];
    for (args, needle) in &cases {
        fails_with(args, needle);
        assert!(!out.exists(), "{args}");
    }
    // the table that was named as an output survives
    assert!(
        railgreen()
            .args(["inspect", "--table"])
            .arg(&table)
            .output()
            .unwrap()
            .status
            .success()
    );
}

#[test]
fn estimate_reads_interact_accelerations_and_recovers_the_force() {
    let table = tiny_table("estimate.rgt");
    let run = tmp("estimate_truth.csv");
    let o = railgreen()
        .args(["interact", "--table"])
        .arg(&table)
        .args(["--roughness", "harmonic:wavelength=0.05,amplitude=5e-6"])
        .args(["--duration", "0.4", "--out"])
        .arg(&run)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // (longer than the estimator's start-up, 0.27 s at 20 m/s) time_s and each wheel's acceleration, plus a 0.5 m/s² sensor bias on wheel 0
    let text = std::fs::read_to_string(&run).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let mut meas = String::from("time_s,accel_0_m_per_s2,accel_1_m_per_s2\n");
    for pair in rows.chunks(2) {
        meas += &format!("{:e},{:e},{:e}\n", pair[0][0], pair[0][6] + 0.5, pair[1][6]);
    }
    let m = tmp("estimate_meas.csv");
    std::fs::write(&m, meas).unwrap();
    let out = tmp("estimate_out.csv");
    let o = railgreen()
        .args(["estimate", "--table"])
        .arg(&table)
        .arg("--measurements")
        .arg(&m)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("roughness band: wavelengths"));
    let est = std::fs::read_to_string(&out).unwrap();
    let mut lines = est.lines();
    assert_eq!(
        lines.next().unwrap(),
        "time_s,wheel,position_m,contact_force_n,rail_displacement_m,roughness_m,settled"
    );
    let est: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(est.len(), rows.len());
    // `settled` is 0 through the start-up and 1 from the time stdout gives on
    let stdout = String::from_utf8_lossy(&o.stdout);
    let valid_from: f64 = stdout
        .split("estimates valid from time_s = ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .map(|t| t.parse().unwrap())
        .unwrap_or_else(|| panic!("no start-up time in {stdout}"));
    let first = est.iter().position(|e| e[6] == 1.0).expect("a settled row");
    assert!(
        (est[first][0] - valid_from).abs() <= 1e-5 * valid_from,
        "{valid_from}"
    );
    assert!(est[..first].iter().all(|e| e[6] == 0.0) && est[first..].iter().all(|e| e[6] == 1.0));
    // over the second half the force of wheel 1 (no bias) is the truth's to the CSV's precision
    let (mut num, mut den) = (0.0, 0.0);
    for (e, t) in est.iter().zip(&rows).skip(rows.len() / 2) {
        assert_eq!((e[0], e[1]), (t[0], t[1]));
        assert!((e[2] - t[2]).abs() < 1e-12, "position {} vs {}", e[2], t[2]);
        if e[1] == 1.0 {
            num += (e[3] - t[4]).powi(2);
            den += (t[4] - 75e3).powi(2);
        }
    }
    assert!((num / den).sqrt() < 0.02, "{}", (num / den).sqrt());
}

#[test]
fn estimate_bad_measurements_name_the_problem_and_write_nothing() {
    let table = tiny_table("estimate_bad.rgt");
    let t = table.display();
    let out = tmp("estimate_bad.csv");
    let o = out.display();
    let dt = 1.0 / (16.0 * 1067.0);
    let write = |name: &str, text: String| {
        let p = tmp(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let good_rows = |n: usize| -> String {
        (0..n)
            .map(|i| format!("{:e},0,0\n", i as f64 * dt))
            .collect()
    };
    let cases = [
        (
            write(
                "m_one.csv",
                format!("time_s,accel_0_m_per_s2\n{}", "0,0\n1e-4,0\n"),
            ),
            "no column `accel_1_m_per_s2`",
        ),
        (
            write(
                "m_step.csv",
                format!(
                    "time_s,accel_0_m_per_s2,accel_1_m_per_s2\n0,0,0\n{:e},0,0\n",
                    1.5 * dt
                ),
            ),
            "one row per table time step",
        ),
        (
            write(
                "m_nan.csv",
                format!(
                    "time_s,accel_0_m_per_s2,accel_1_m_per_s2\n{}{:e},NaN,0\n",
                    good_rows(3),
                    3.0 * dt
                ),
            ),
            "column `accel_0_m_per_s2`: `NaN` is not a finite number",
        ),
        (
            write(
                "m_force.csv",
                format!(
                    "time_s,accel_0_m_per_s2,accel_1_m_per_s2,force_0_n\n0,0,0,1\n{dt:e},0,0,1\n"
                ),
            ),
            "1 of 2 force columns",
        ),
        (
            write(
                "m_first.csv",
                "t,accel_0_m_per_s2,accel_1_m_per_s2\n0,0,0\n".into(),
            ),
            "the first column must be `time_s`",
        ),
    ];
    for (file, needle) in &cases {
        fails_with(
            &format!(
                "estimate --table {t} --measurements {} --out {o}",
                file.display()
            ),
            needle,
        );
        assert!(!out.exists());
    }
    fails_with(
        &format!("estimate --table {t} --measurements /nonexistent.csv --out {o}"),
        "/nonexistent.csv",
    );
    let m = write(
        "m_ok.csv",
        format!("time_s,accel_0_m_per_s2,accel_1_m_per_s2\n{}", good_rows(4)),
    );
    fails_with(
        &format!(
            "estimate --table {t} --measurements {} --out {}",
            m.display(),
            m.display()
        ),
        "--measurements",
    );
    fails_with(
        &format!(
            "estimate --table {t} --measurements {} --out {o} --highpass-wavelength 0",
            m.display()
        ),
        "--highpass-wavelength",
    );
    assert!(!out.exists());
}

/// Cheap scenario keys (4 steps per period, 2 phases, 2 ms memory, 8 grid points per bay).
const CHEAP: &str = "frequency_hz = 1067.0\nsamples_per_period = 4.0\nphases = 2\nmemory = 0.002\npoints_per_bay = 8\n";

#[test]
fn batch_builds_every_table_as_precompute_would_and_indexes_them() {
    let dir = tmp("batch_ok");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let batch = dir.join("fleet.toml");
    std::fs::write(
        &batch,
        format!(
            "[defaults]\n{CHEAP}\n[sweep]\nspeeds = [20, 40.0]\nloads = [[0.0, 1.8]]\n\n\
             [[scenario]]\nname = \"alone\"\nspeed_m_per_s = 30.0\nloads = [0.0]\nstorage = \"i16\"\n\
             dt = 2.5e-4\ntrack = \"mine.toml\"\n"
        ),
    )
    .unwrap();
    // a track file named relative to the batch file (the test runs elsewhere)
    std::fs::write(
        dir.join("mine.toml"),
        paper_toml().replace("kr = 280000000.0", "kr = 3e8"),
    )
    .unwrap();
    let out = dir.join("tables");
    let o = railgreen()
        .args(["precompute", "--quiet", "--batch"])
        .arg(&batch)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("index.json")).unwrap()).unwrap();
    let tables = index["tables"].as_array().unwrap();
    let names: Vec<&str> = tables.iter().map(|t| t["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["paper_v20_l0", "paper_v40_l0", "alone"]);
    // Each table is byte for byte what `precompute --scenario` builds from its
    // index entry's scenario file, and the entry's size is the file's.
    for t in tables {
        let file = out.join(t["file"].as_str().unwrap());
        let bytes = std::fs::read(&file).unwrap();
        assert_eq!(t["bytes"].as_u64().unwrap() as usize, bytes.len());
        let scenario = dir.join(format!("{}.scenario.toml", t["name"].as_str().unwrap()));
        std::fs::write(&scenario, t["scenario_toml"].as_str().unwrap()).unwrap();
        let alone = dir.join("alone.rgt");
        let st = railgreen()
            .args([
                "precompute",
                "--quiet",
                "--track",
                t["track"].as_str().unwrap(),
            ])
            .arg("--scenario")
            .arg(&scenario)
            .arg("--out")
            .arg(&alone)
            .output()
            .unwrap();
        assert!(
            st.status.success(),
            "{}",
            String::from_utf8_lossy(&st.stderr)
        );
        assert!(
            std::fs::read(&alone).unwrap() == bytes,
            "{}",
            file.display()
        );
    }
    assert_eq!(tables[2]["load_positions_m"], serde_json::json!([0.0]));
    // the scenario's dt replaced the defaults' samples_per_period; its own track was used
    assert_eq!(tables[2]["dt_s"], serde_json::json!(2.5e-4));
    assert_eq!(
        tables[2]["track"].as_str().unwrap(),
        dir.join("mine.toml").display().to_string()
    );
    assert_ne!(tables[2]["track_hash"], tables[0]["track_hash"]);
    assert_eq!(tables[1]["speed_m_per_s"], serde_json::json!(40.0));
}

/// The names in `dir` of railgreen's temporary files and work folders.
fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|d| {
            d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(".railgreen-"))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn sigint_or_sigterm_during_demo_leaves_no_work_folder() {
    for (signal, code) in [("TERM", 143), ("INT", 130)] {
        let root = tmp(&format!("demo_{signal}"));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        let out = root.join("demo");
        let mut child = railgreen()
            .args(["demo", "--quick", "--quiet", "--out"])
            .arg(&out)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Wait until the work folder exists (the demo is under way).
        let t0 = std::time::Instant::now();
        while leftovers(&out).is_empty() {
            assert!(t0.elapsed().as_secs() < 60, "no work folder appeared");
            assert!(child.try_wait().unwrap().is_none(), "the demo ended first");
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
        let st = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(st.success());
        let o = child.wait_with_output().unwrap();
        assert_eq!(
            o.status.code(),
            Some(code),
            "{signal}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert_eq!(leftovers(&out), Vec::<String>::new(), "{signal}");
        // the folder the demo made is gone with its work folder
        assert!(!out.exists(), "{signal}");
    }
}

#[test]
fn stale_work_folders_of_ended_runs_are_removed_by_the_next() {
    let dir = tmp("stale");
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("tables");
    std::fs::create_dir_all(&out).unwrap();
    // as an interrupted run leaves it: a pid above any pid_max, partial files
    let stale = out.join(".railgreen-4199999-Ab12Cd");
    std::fs::create_dir(&stale).unwrap();
    std::fs::write(stale.join("x.rgt"), b"partial").unwrap();
    let batch = dir.join("b.toml");
    std::fs::write(
        &batch,
        format!("[[scenario]]\nname = \"a\"\nspeed = 20.0\nloads = [0.0]\n{CHEAP}"),
    )
    .unwrap();
    let o = railgreen()
        .args(["precompute", "--quiet", "--batch"])
        .arg(&batch)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(leftovers(&out), Vec::<String>::new());
    assert!(out.join("a.rgt").exists());
}

#[test]
fn a_failed_batch_leaves_no_out_folder_it_made() {
    let dir = tmp("batch_fail_folder");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let batch = dir.join("b.toml");
    // the second scenario fails in its build, after the first was built
    std::fs::write(
        &batch,
        format!(
            "[[scenario]]\nname = \"ok\"\nspeed = 20.0\nloads = [0.0]\n{CHEAP}\n\
             [[scenario]]\nname = \"big\"\nspeed = 20.0\nloads = [0.0]\n{}",
            CHEAP
                .replace("memory = 0.002", "memory = 1.0")
                .replace("samples_per_period = 4.0", "samples_per_period = 64.0")
        ),
    )
    .unwrap();
    let out = dir.join("new/tables");
    let o = railgreen()
        .args(["precompute", "--quiet", "--max-memory", "300M", "--batch"])
        .arg(&batch)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!dir.join("new").exists());
}

#[test]
fn a_batch_over_max_time_is_refused_before_any_build() {
    let dir = tmp("batch_time");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let batch = dir.join("b.toml");
    std::fs::write(
        &batch,
        format!("[defaults]\n{CHEAP}\n[sweep]\nspeeds = [20, 30, 40]\nloads = [[0.0]]\n"),
    )
    .unwrap();
    let out = dir.join("tables");
    let o = railgreen()
        .args(["precompute", "--quiet", "--max-time", "1e-6", "--batch"])
        .arg(&batch)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("this batch of 3 tables would need about"),
        "{err}"
    );
    assert!(err.contains("--max-time"), "{err}");
    // refused before the first build: nothing built, no folder made
    assert!(!String::from_utf8_lossy(&o.stdout).contains(".rgt"));
    assert!(!out.exists());
    // within the limit it builds
    let o = railgreen()
        .args(["precompute", "--quiet", "--max-time", "600", "--batch"])
        .arg(&batch)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_bad_batch_names_the_scenario_and_leaves_the_folder_empty() {
    let dir = tmp("batch_bad");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("tables");
    // the folder exists (so "nothing left in it" can fail)
    std::fs::create_dir_all(&out).unwrap();
    let case = |name: &str, text: String, needle: &str| -> String {
        let batch = dir.join(name);
        std::fs::write(&batch, text).unwrap();
        let o = railgreen()
            .args(["precompute", "--quiet", "--max-memory", "300M", "--batch"])
            .arg(&batch)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains("railgreen: error: "), "{name}: {err}");
        assert!(err.contains(needle), "{name}: `{needle}` not in {err}");
        let left: Vec<_> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert!(left.is_empty(), "{name}: {left:?}");
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let good = |name: &str| {
        format!("[[scenario]]\nname = \"{name}\"\nspeed = 20.0\nloads = [0.0]\n{CHEAP}")
    };
    // a scenario that only fails in its build comes after one that builds: still nothing written
    let stdout = case(
        "late.toml",
        format!(
            "{}\n[[scenario]]\nname = \"slow\"\nspeed = 20.0\nloads = [0.0]\n{}",
            good("ok"),
            CHEAP
                .replace("memory = 0.002", "memory = 1.0")
                .replace("samples_per_period = 4.0", "samples_per_period = 64.0")
        ),
        "scenario `slow`: the Green's matrices of this table",
    );
    assert!(stdout.contains("ok.rgt: N=1"), "{stdout}");
    case(
        "negative.toml",
        format!(
            "{}\n[[scenario]]\nname = \"neg\"\nspeed = -5.0\nloads = [0.0]\n",
            good("ok")
        ),
        "scenario `neg`: speed",
    );
    case(
        "twice.toml",
        format!("{}\n{}", good("a"), good("A")),
        "two scenarios are named `a` and `A`",
    );
    case(
        "aliases.toml",
        format!("{}speed_m_per_s = 20.0\n", good("b")),
        "`speed` is given twice",
    );
    case(
        "typo.toml",
        "[sweep]\nspeds = [20]\n".to_string(),
        "sweep.speds",
    );
    case("empty.toml", String::new(), "no scenarios");
    case("path.toml", good("../escape"), "scenario name `../escape`");
    fails_with(
        &format!(
            "precompute --batch {} --out x",
            dir.join("missing.toml").display()
        ),
        "missing.toml",
    );
}

/// A small table set at 20, 25 and 30 m/s (the tiny table's scenario).
fn tiny_set(name: &str) -> (PathBuf, String) {
    let out = tmp(name);
    let o = railgreen()
        .args(["precompute", "--speeds", "20:30:5"])
        .args(TINY_SCENARIO)
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (out, String::from_utf8_lossy(&o.stdout).into_owned())
}

#[test]
fn a_table_set_is_built_and_run_along_a_speed_profile() {
    let (set, report) = tiny_set("set.rgs");
    assert!(
        report.contains("3 speeds [20.0, 25.0, 30.0] m/s"),
        "{report}"
    );
    assert!(
        report.contains("20.00..25.00")
            && report.contains("nearest")
            && report.contains("interpolated"),
        "{report}"
    );
    // the same steps judged for broadband loads
    assert!(
        report.contains("independent random loads at every wheel, 50–1200 Hz"),
        "{report}"
    );
    let bytes = std::fs::read(&set).unwrap();
    assert_eq!(&bytes[..8], b"RAILGRS\0");
    let o = railgreen()
        .args(["inspect", "--table"])
        .arg(&set)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(json["format"], "table set");
    assert_eq!(
        json["speeds_m_per_s"],
        serde_json::json!([20.0, 25.0, 30.0])
    );
    assert_eq!(json["speed_steps"].as_array().map(Vec::len), Some(2));
    assert_eq!(json["tables"][2]["speed_m_per_s"], 30.0);
    let nearest = json["speed_steps"][0]["nearest_error_midway"]
        .as_f64()
        .unwrap();
    assert!(nearest > 0.0 && nearest.is_finite());
    let low_modes = json["speed_steps"][0]["interpolated_error_midway"]
        .as_f64()
        .unwrap();
    assert!(low_modes >= 0.0 && low_modes.is_finite());
    assert_eq!(json["band_hz"], serde_json::json!([50.0, 1200.0]));
    let band = json["speed_steps_band"][1]["nearest_error_midway"]
        .as_f64()
        .unwrap();
    assert!(band > 0.0 && band.is_finite());
    // a ramp 20 -> 30 m/s at 50 m/s^2: every table is used, the position follows the distance
    let csv = tmp("set_ramp.csv");
    let o = railgreen()
        .args(["simulate", "--table"])
        .arg(&set)
        .args([
            "--speed-profile",
            "ramp:from=20,to=30,accel=50",
            "--load",
            "constant:1000",
        ])
        .args(["--duration", "0.3", "--blend", "nearest", "--out"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // nearest has no head cache to report
    assert!(!String::from_utf8_lossy(&o.stderr).contains("head cache"));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some(
            "time_s,position_m,speed_m_per_s,table_speed_m_per_s,load_index,load_n,displacement_m"
        )
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let used: std::collections::BTreeSet<u64> = rows.iter().map(|r| r[3] as u64).collect();
    assert_eq!(used.into_iter().collect::<Vec<_>>(), [20, 25, 30]);
    let last = rows.iter().rev().find(|r| r[4] == 0.0).unwrap();
    // 0.2 s of ramp (5 m) then 0.1 s at 30 m/s (3 m): 8 m; speed 30
    assert!((last[1] - 8.0).abs() < 0.01 && last[2] == 30.0, "{last:?}");
    assert!(rows.iter().all(|r| r[6].is_finite() && r[6] > 0.0));
    // the same from a CSV profile
    let profile = tmp("profile.csv");
    std::fs::write(&profile, "time_s,speed_m_per_s\n0,20\n0.2,30\n").unwrap();
    let csv2 = tmp("set_ramp2.csv");
    let o = railgreen()
        .args(["simulate", "--table"])
        .arg(&set)
        .arg("--speed-profile")
        .arg(format!("csv:{}", profile.display()))
        .args([
            "--load",
            "constant:1000",
            "--duration",
            "0.3",
            "--blend",
            "nearest",
            "--out",
        ])
        .arg(&csv2)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // the same history to rounding (the two profiles integrate the distance differently)
    let rows2: Vec<Vec<f64>> = std::fs::read_to_string(&csv2)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows2.len(), rows.len());
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * a.abs().max(b.abs()) + 1e-12;
    for (a, b) in rows.iter().zip(&rows2) {
        assert!(
            a.iter().zip(b).all(|(x, y)| close(*x, *y)),
            "{a:?} vs {b:?}"
        );
    }
    let ramp_with = |flags: &[&str], out: &std::path::Path| {
        railgreen()
            .args(["simulate", "--table"])
            .arg(&set)
            .args(["--speed-profile", "ramp:from=20,to=30,accel=50"])
            .args(["--load", "constant:1000", "--duration", "0.3"])
            .args(flags)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    let read_rows = |path: &std::path::Path| -> Vec<Vec<f64>> {
        std::fs::read_to_string(path)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect()
    };
    // the default blend, interpolated: heads linear in speed from the state's cache
    let csv3 = tmp("set_ramp_interpolated.csv");
    let o = ramp_with(&[], &csv3);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // the default refresh: the whole cache in at most 60 ms
    let head_note = |o: &std::process::Output| {
        let err = String::from_utf8_lossy(&o.stderr);
        let note = err.lines().find(|l| l.contains("interpolated: head cache"));
        note.unwrap().to_string()
    };
    let note = head_note(&o);
    let every_ms: f64 = note
        .split("every ")
        .nth(1)
        .unwrap()
        .trim_end_matches(" ms")
        .parse()
        .unwrap();
    // (a small cache, one weight a step, is renewed sooner)
    assert!(every_ms > 0.0 && every_ms <= 60.1, "{note}");
    // --quiet: no notes
    let o = ramp_with(&["--quiet"], &csv3);
    assert!(o.status.success() && o.stderr.is_empty(), "{o:?}");
    let rows3 = read_rows(&csv3);
    assert_eq!(rows3.len(), rows.len());
    for (a, b) in rows.iter().zip(&rows3) {
        // same positions and speeds; the deflection within a few % of nearest's
        assert!(close(a[1], b[1]) && a[2] == b[2], "{a:?} vs {b:?}");
        assert!((a[6] - b[6]).abs() <= 5e-2 * a[6].abs(), "{a:?} vs {b:?}");
    }
    assert!(rows.iter().zip(&rows3).any(|(a, b)| a[6] != b[6]));
    // --head-refresh-ms: a re-blend of the whole cache every step follows the
    // ramp more closely than every 60 ms: the outputs differ, within 1 %
    let csv4 = tmp("set_ramp_interpolated_fast.csv");
    let dt_ms = rows3.iter().find(|r| r[0] > 0.0).unwrap()[0] * 1e3; // time_s of step 1
    let every_step = format!("{dt_ms}");
    let o = ramp_with(
        &["--blend", "interpolated", "--head-refresh-ms", &every_step],
        &csv4,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let note = head_note(&o);
    let len: usize = note
        .split("cache of ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        note.contains(&format!(", {len} re-blended a step")),
        "{note}"
    );
    let rows4 = read_rows(&csv4);
    let differ = rows3
        .iter()
        .zip(&rows4)
        .filter(|(a, b)| a[6] != b[6])
        .count();
    assert!(
        differ > rows3.len() / 4,
        "{differ} of {} rows differ",
        rows3.len()
    );
    for (a, b) in rows3.iter().zip(&rows4) {
        assert!((a[6] - b[6]).abs() <= 1e-2 * a[6].abs(), "{a:?} vs {b:?}");
    }
    // without --duration: the longest table memory plus three bays along the profile
    let o = railgreen()
        .args(["simulate", "--table"])
        .arg(&set)
        .args(["--speed-profile", "ramp:from=20,to=30,accel=50"])
        .args(["--load", "constant:1000", "--quiet", "--out"])
        .arg(tmp("set_ramp_default_duration.csv"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let last_t = read_rows(&tmp("set_ramp_default_duration.csv"))
        .last()
        .unwrap()[0];
    // 1.8 m from 20 m/s at 50 m/s²: 0.0817 s, plus the 2 ms memory
    assert!((last_t - 0.0837).abs() < 1e-3, "{last_t}");
    // --tail-split-hz: the tiny tables have no tail (memory 2 ms < H), so no mode to split
    let csv5 = tmp("set_ramp_interpolated_split.csv");
    let o = ramp_with(&["--tail-split-hz", "0"], &csv5);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read_rows(&csv5), rows3);
    // --tail-warmup: a share of the memory, 0..=1; without tails it changes nothing
    let csv6 = tmp("set_ramp_nearest_warmup.csv");
    let o = ramp_with(&["--blend", "nearest", "--tail-warmup", "0.25"], &csv6);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read_rows(&csv6), rows);
    // refused, nothing written: (flags, the flag named, what the error says)
    for (flags, flag, says) in [
        (
            &["--blend", "nearest", "--head-refresh-ms", "40"][..],
            "--head-refresh-ms",
            "only for --blend interpolated",
        ),
        (
            &["--head-refresh-ms", "0"],
            "--head-refresh-ms",
            "at least one time step",
        ),
        (
            &["--head-refresh-ms", "NaN"],
            "--head-refresh-ms",
            "at least one time step",
        ),
        (
            &["--head-refresh-ms", "1e-6"],
            "--head-refresh-ms",
            "at least one time step of the set",
        ),
        (
            &["--blend", "nearest", "--tail-warmup=1.5"],
            "--tail-warmup",
            "0 to 1",
        ),
        (
            &["--blend", "nearest", "--tail-warmup=-0.1"],
            "--tail-warmup",
            "0 to 1",
        ),
        (
            &["--blend", "nearest", "--tail-warmup=NaN"],
            "--tail-warmup",
            "0 to 1",
        ),
        (
            &["--tail-warmup", "0.25"],
            "--tail-warmup",
            "only for --blend nearest",
        ),
        (
            &["--blend", "nearest", "--tail-split-hz", "1500"],
            "--tail-split-hz",
            "only for --blend interpolated",
        ),
        (&["--tail-split-hz=-1"], "--tail-split-hz", "0 Hz or more"),
        (&["--tail-split-hz=NaN"], "--tail-split-hz", "0 Hz or more"),
    ] {
        let o = ramp_with(flags, &tmp("never.csv"));
        assert_eq!(o.status.code(), Some(2), "{o:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(flag) && err.contains(says), "{err}");
        assert!(!tmp("never.csv").exists());
    }
    // two blends: anything else is refused at parse time, naming both
    for other in [
        "cubic",
        "linear",
        "linear-head",
        "linear-cached",
        "linear-low-modes",
    ] {
        let o = ramp_with(&["--blend", other], &tmp("never.csv"));
        assert_eq!(o.status.code(), Some(2), "{o:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&format!("invalid value '{other}' for '--blend <BLEND>'"))
                && err.contains("[possible values: interpolated, nearest]"),
            "{err}"
        );
        assert!(!tmp("never.csv").exists());
    }
    // refusals, nothing written
    let s = set.display();
    let out = tmp("never.csv");
    let o = out.display();
    fails_with(
        &format!(
            "simulate --table {s} --speed-profile ramp:from=20,to=40,accel=50 --load constant:1 --duration 0.3 --out {o}"
        ),
        "outside the set's 20..30 m/s",
    );
    fails_with(
        &format!("simulate --table {s} --load constant:1 --duration 0.3 --out {o}"),
        "give --speed-profile",
    );
    fails_with(
        &format!(
            "simulate --table {s} --speed-profile ramp:from=20,to=30 --load constant:1 --duration 0.3 --out {o}"
        ),
        "needs from=, to= and accel=",
    );
    fails_with(
        &format!(
            "simulate --table {s} --speed-profile ramp:from=20,to=30,accel=5 --blend cubic --load constant:1 --duration 0.3 --out {o}"
        ),
        "--blend",
    );
    fails_with(
        &format!(
            "estimate --table {s} --measurements {} --out {o}",
            tmp("never_read.csv").display()
        ),
        "give --speed-profile",
    );
    let single = tiny_table("single_for_profile.rgt");
    fails_with(
        &format!(
            "simulate --table {} --speed-profile ramp:from=20,to=30,accel=5 --load constant:1 --duration 0.3 --out {o}",
            single.display()
        ),
        "needs a table set",
    );
    fails_with(
        &format!("precompute --speeds 30,20 --loads 0 --out {o}"),
        "strictly increasing",
    );
    let mut corrupt = bytes.clone();
    let at = corrupt.len() - 9;
    corrupt[at] ^= 1;
    let bad = tmp("corrupt.rgs");
    std::fs::write(&bad, &corrupt).unwrap();
    fails_with(
        &format!(
            "simulate --table {} --speed-profile ramp:from=20,to=30,accel=5 --load constant:1 --duration 0.3 --out {o}",
            bad.display()
        ),
        "table 2 of the set",
    );
    assert!(!out.exists());
}

#[test]
fn a_closed_or_full_stdout_is_not_a_panic() {
    let table = tiny_table("stdout_closed.rgt");
    // a pipe whose reader is gone: the command finishes quietly
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = railgreen()
        .args(["inspect", "--table"])
        .arg(&table)
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // a full device: a clear error, exit 2
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let o = railgreen()
        .args(["inspect", "--table"])
        .arg(&table)
        .stdout(full)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("railgreen: error: standard output:"),
        "{err}"
    );
}

#[test]
fn a_table_file_over_max_memory_is_refused_before_it_is_read() {
    let table = tiny_table("over_limit.rgt");
    let len = std::fs::metadata(&table).unwrap().len();
    let o = railgreen()
        .args(["--max-memory", "100", "inspect", "--table"])
        .arg(&table)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("{len} bytes, more than the limit of 100 bytes")),
        "{err}"
    );
    // A foreign file is refused by its header, a truncated table by its size.
    let foreign = tmp("foreign.rgt");
    std::fs::write(&foreign, vec![b'x'; 4096]).unwrap();
    let short = tmp("short.rgt");
    let bytes = std::fs::read(&table).unwrap();
    std::fs::write(&short, &bytes[..bytes.len() / 2]).unwrap();
    for (file, want) in [(&foreign, "magic is"), (&short, "truncated")] {
        let o = railgreen()
            .args(["inspect", "--table"])
            .arg(file)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).to_lowercase();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("not a valid railgreen table"), "{err}");
        assert!(err.contains(want), "{want}: {err}");
    }
}

#[test]
fn track_info_to_a_closed_or_full_stdout_is_not_a_panic() {
    for args in [&["--toml"][..], &[][..]] {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let o = railgreen()
            .args(["track-info", "--track", "paper"])
            .args(args)
            .stdout(writer)
            .stderr(std::process::Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let o = railgreen()
            .args(["track-info", "--track", "paper"])
            .args(args)
            .stdout(full)
            .stderr(std::process::Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.starts_with("railgreen: error: standard output:"),
            "{err}"
        );
    }
}

/// `interact` on a table set along a speed profile: at a constant 20 m/s it
/// is `interact` on the 20 m/s table (to f32 rounding of the odometry); on a
/// ramp the wheels' positions follow the travelled distance; a profile on a
/// single table or outside the set is refused, nothing written.
#[test]
fn interact_runs_a_table_set_along_a_speed_profile() {
    let (set, _) = tiny_set("interact_set.rgs");
    let single = tiny_table("interact_single.rgt");
    let rough = "harmonic:wavelength=0.05,amplitude=2e-6";
    let run = |table: &Path, extra: &[String], out: &Path| {
        let o = railgreen()
            .args(["interact", "--table"])
            .arg(table)
            .args(["--roughness", rough, "--duration", "0.2"])
            .args(extra)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(out).unwrap();
        let rows: Vec<Vec<f64>> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        rows
    };
    let constant = tmp("interact_constant.csv");
    let fixed = run(&single, &[], &constant);
    let profile = tmp("interact_profile.csv");
    std::fs::write(&profile, "time_s,speed_m_per_s\n0,20\n").unwrap();
    let along = tmp("interact_along.csv");
    let scheduled = run(
        &set,
        &[
            "--speed-profile".into(),
            format!("csv:{}", profile.display()),
        ],
        &along,
    );
    assert_eq!(fixed.len(), scheduled.len());
    let force = |r: &Vec<f64>| r[4];
    let dynamic: f64 = fixed
        .iter()
        .map(|r| (force(r) - 75e3).abs())
        .fold(0.0, f64::max);
    assert!(
        dynamic > 10.0,
        "the roughness must excite the wheels: {dynamic} N"
    );
    for (a, b) in fixed.iter().zip(&scheduled) {
        assert!((a[2] - b[2]).abs() < 1e-9, "position {a:?} vs {b:?}");
        assert!(
            (force(a) - force(b)).abs() <= 1e-3 * dynamic,
            "{a:?} vs {b:?}"
        );
    }
    // a ramp 20 -> 30 m/s at 50 m/s^2: 0.2 s of ramp, 5 m travelled
    let ramp = tmp("interact_ramp.csv");
    let rows = run(
        &set,
        &[
            "--speed-profile".into(),
            "ramp:from=20,to=30,accel=50".into(),
            "--blend".into(),
            "nearest".into(),
        ],
        &ramp,
    );
    let last = rows.iter().rev().find(|r| r[1] == 0.0).unwrap();
    assert!((last[2] - 5.0).abs() < 0.01, "{last:?}");
    assert!(rows.iter().all(|r| force(r).is_finite() && force(r) > 0.0));
    // interpolated (the default) with its head cache renewed within 60 ms and
    // every millisecond: the faster refresh follows the ramp (50 m/s²) more
    // closely, within a few % of the dynamic force
    let rows_default = run(
        &set,
        &[
            "--speed-profile".into(),
            "ramp:from=20,to=30,accel=50".into(),
        ],
        &tmp("interact_ramp_default.csv"),
    );
    let rows_head = run(
        &set,
        &[
            "--speed-profile".into(),
            "ramp:from=20,to=30,accel=50".into(),
            "--blend".into(),
            "interpolated".into(),
            "--head-refresh-ms".into(),
            "1".into(),
        ],
        &tmp("interact_ramp_head.csv"),
    );
    assert_eq!(rows_head.len(), rows.len());
    for (a, b) in rows_default.iter().zip(&rows_head) {
        assert!(
            (force(a) - force(b)).abs() <= 1e-1 * dynamic,
            "{a:?} vs {b:?}"
        );
    }
    let (s, o) = (set.display(), tmp("interact_never.csv"));
    let o = o.display();
    fails_with(
        &format!(
            "interact --table {s} --roughness {rough} --duration 0.2 --speed-profile ramp:from=20,to=30,accel=50 --blend nearest --head-refresh-ms 40 --out {o}"
        ),
        "--head-refresh-ms: only for --blend interpolated",
    );
    fails_with(
        &format!(
            "interact --table {s} --roughness {rough} --duration 0.2 --speed-profile ramp:from=20,to=40,accel=50 --out {o}"
        ),
        "outside the set's 20..30 m/s",
    );
    fails_with(
        &format!("interact --table {s} --roughness {rough} --duration 0.2 --out {o}"),
        "give --speed-profile",
    );
    fails_with(
        &format!(
            "interact --table {} --roughness {rough} --duration 0.2 --speed-profile ramp:from=20,to=30,accel=5 --out {o}",
            single.display()
        ),
        "needs a table set",
    );
    assert!(!Path::new(&o.to_string()).exists());
}

/// Negative numbers are values, with or without `=`: load positions,
/// receptance distances and the source position.
#[test]
fn negative_numbers_are_values_not_flags() {
    let table = tmp("negative_loads.rgt");
    let o = railgreen()
        .args(["precompute", "--speed", "20", "--loads", "-1.8,0"])
        .args(&TINY_SCENARIO[2..])
        .arg(&table)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = railgreen()
        .args(["inspect", "--table"])
        .arg(&table)
        .output()
        .unwrap();
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(json["load_positions_m"], serde_json::json!([-1.8, 0.0]));

    let csv = tmp("negative_receptance.csv");
    let receptance = |extra: &[&str]| {
        let o = railgreen()
            .args(["receptance", "--f-min", "100", "--f-max", "100"])
            .args(extra)
            .arg("--out")
            .arg(&csv)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(&csv).unwrap();
        // (distance_m, source_m) of every row
        text.lines()
            .skip(1)
            .map(|l| {
                let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                (f[1], f[2])
            })
            .collect::<Vec<_>>()
    };
    let rows = receptance(&["--distances", "-0.3,0,0.3"]);
    assert_eq!(rows, [(-0.3, 0.3), (0.0, 0.3), (0.3, 0.3)]);
    let rows = receptance(&["--distances", "0", "--source", "-0.1"]);
    assert_eq!(rows, [(0.0, -0.1)]);
    let rows = receptance(&["--distances=-0.6", "--source=-0.1"]);
    assert_eq!(rows, [(-0.6, -0.1)]);
    // a value still has to be a number
    fails_with(
        &format!("receptance --distances -0.3,x --out {}", csv.display()),
        "`x` is not a number",
    );
    fails_with(
        &format!("receptance --source -x --out {}", csv.display()),
        "unexpected argument '-x'",
    );
}

/// Without --duration a run lasts the table's memory plus three bays of travel.
#[test]
fn the_default_duration_is_the_memory_and_three_bays_of_travel() {
    let table = tiny_table("default_duration.rgt");
    let out = tmp("default_duration.csv");
    let o = railgreen()
        .args(["simulate", "--load", "constant:1", "--quiet", "--table"])
        .arg(&table)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = railgreen()
        .args(["inspect", "--table"])
        .arg(&table)
        .output()
        .unwrap();
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let dt = json["dt_s"].as_f64().unwrap();
    let memory = json["memory_lags"].as_f64().unwrap() * dt;
    let want = memory + 3.0 * 0.6 / 20.0;
    let text = std::fs::read_to_string(&out).unwrap();
    let last: f64 = text
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((last - want).abs() <= dt, "{last} vs {want}");
}

/// The rows of a CSV with a header, every field a number.
fn numeric_rows(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

/// `interact` on `table` with `extra` flags over a harmonic roughness for
/// 0.2 s: its rows and the measurements CSV of its wheel accelerations
/// (two wheels) in `meas`.
fn interact_measurements(table: &Path, extra: &[&str], name: &str) -> (Vec<Vec<f64>>, PathBuf) {
    let truth = tmp(&format!("{name}_truth.csv"));
    let o = railgreen()
        .args(["interact", "--table"])
        .arg(table)
        .args(["--roughness", "harmonic:wavelength=0.05,amplitude=2e-6"])
        .args(["--duration", "0.2"])
        .args(extra)
        .arg("--out")
        .arg(&truth)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = numeric_rows(&truth);
    let mut meas = String::from("time_s,accel_0_m_per_s2,accel_1_m_per_s2\n");
    for pair in rows.chunks(2) {
        assert_eq!((pair[0][1], pair[1][1]), (0.0, 1.0));
        meas += &format!("{:e},{:e},{:e}\n", pair[0][0], pair[0][6], pair[1][6]);
    }
    let m = tmp(&format!("{name}_meas.csv"));
    std::fs::write(&m, meas).unwrap();
    (rows, m)
}

/// `estimate` on `table` over `meas` with `extra` flags: its rows and stdout.
fn estimate_rows(table: &Path, meas: &Path, extra: &[&str], name: &str) -> (Vec<Vec<f64>>, String) {
    let out = tmp(&format!("{name}_est.csv"));
    let o = railgreen()
        .args(["estimate", "--table"])
        .arg(table)
        .arg("--measurements")
        .arg(meas)
        .args(extra)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let header = std::fs::read_to_string(&out).unwrap();
    assert_eq!(
        header.lines().next().unwrap(),
        "time_s,wheel,position_m,contact_force_n,rail_displacement_m,roughness_m,settled"
    );
    (
        numeric_rows(&out),
        String::from_utf8_lossy(&o.stdout).into_owned(),
    )
}

/// The RMS of `est[.][ce] - truth[.][ct]` relative to that of the truth's
/// dynamic part (about its mean), over the second half of the rows (the
/// estimator's filters settled).
fn relative_rms(est: &[Vec<f64>], ce: usize, truth: &[Vec<f64>], ct: usize) -> f64 {
    let half = truth.len() / 2;
    let mean = truth[half..].iter().map(|r| r[ct]).sum::<f64>() / (truth.len() - half) as f64;
    let (mut num, mut den) = (0.0, 0.0);
    for (e, t) in est.iter().zip(truth).skip(half) {
        assert_eq!((e[0], e[1]), (t[0], t[1]), "time and wheel");
        num += (e[ce] - t[ct]).powi(2);
        den += (t[ct] - mean).powi(2);
    }
    assert!(den > 0.0, "column {ct} of the truth does not move");
    (num / den).sqrt()
}

/// `estimate` on a table set along a speed profile: at a constant 20 m/s
/// it is `estimate` on the 20 m/s table (contact force, rail displacement
/// and roughness within 1e-5 of their largest dynamic part: the f32 rounding
/// of the odometry's phase); along a ramp it recovers the rail displacement
/// and roughness of a coupled run along the same ramp, with the wheels where
/// the ramp takes them, and the same measurements along the wrong profile
/// miss them.
#[test]
fn estimate_runs_a_table_set_along_a_speed_profile() {
    let (set, _) = tiny_set("estimate_set.rgs");
    let single = tiny_table("estimate_set_single.rgt");
    let (_, meas) = interact_measurements(&single, &[], "est_const");
    let (alone, said_alone) = estimate_rows(&single, &meas, &[], "est_alone");
    let profile = tmp("est_profile.csv");
    std::fs::write(&profile, "time_s,speed_m_per_s\n0,20\n").unwrap();
    let csv_profile = format!("csv:{}", profile.display());
    let band = |s: &str| {
        s.lines()
            .find(|l| l.starts_with("roughness band"))
            .unwrap_or_else(|| panic!("no band in {s}"))
            .to_string()
    };
    for (spec, name) in [("constant:20", "est_along"), (&csv_profile[..], "est_csv")] {
        let (along, said) = estimate_rows(&set, &meas, &["--speed-profile", spec], name);
        assert_eq!(along.len(), alone.len(), "{spec}");
        // columns 3, 4, 5: contact force, rail displacement, roughness
        for c in 3..6 {
            let mean = alone.iter().map(|r| r[c]).sum::<f64>() / alone.len() as f64;
            let scale = alone
                .iter()
                .map(|r| (r[c] - mean).abs())
                .fold(0.0, f64::max);
            assert!(scale > 0.0, "column {c} does not move");
            for (a, b) in alone.iter().zip(&along) {
                assert_eq!((a[0], a[1]), (b[0], b[1]));
                assert!((a[2] - b[2]).abs() < 1e-9, "position {a:?} vs {b:?}");
                assert!(
                    (a[c] - b[c]).abs() <= 1e-5 * scale,
                    "{spec}, column {c}: {a:?} vs {b:?}"
                );
            }
        }
        // the same band, from the same speed
        assert!(band(&said).contains("at 20 m/s"), "{said}");
        assert_eq!(
            band(&said).split(" (").next(),
            band(&said_alone).split(" (").next()
        );
    }
    // along a ramp 20 -> 30 m/s at 50 m/s², measured on a coupled run along it
    let ramp = ["--speed-profile", "ramp:from=20,to=30,accel=50"];
    let (truth, meas) = interact_measurements(&set, &ramp, "est_ramp");
    let (est, said) = estimate_rows(&set, &meas, &ramp, "est_ramp");
    assert_eq!(est.len(), truth.len());
    for (e, t) in est.iter().zip(&truth) {
        assert!((e[2] - t[2]).abs() < 1e-6, "position {e:?} vs {t:?}");
        assert!(e[3..6].iter().all(|v| v.is_finite()), "{e:?}");
    }
    // 0.2 s of ramp: 5 m travelled
    let last = est.iter().rev().find(|r| r[1] == 0.0).unwrap();
    assert!((last[2] - 5.0).abs() < 0.01, "{last:?}");
    // the contact force comes from the accelerations alone; the rail
    // displacement and the roughness from the set's tables along the ramp
    // (est: 3 force, 4 rail, 5 roughness; truth: 4 force, 7 rail, 3 roughness)
    let force = relative_rms(&est, 3, &truth, 4);
    let rail = relative_rms(&est, 4, &truth, 7);
    let roughness = relative_rms(&est, 5, &truth, 3);
    assert!(force < 0.03, "force {force}");
    assert!(rail < 0.03, "rail {rail}");
    assert!(roughness < 0.2, "roughness {roughness}");
    assert!(
        band(&said).contains("4 steps of travel at 30 m/s")
            && band(&said).contains("1 m at 20 m/s"),
        "{said}"
    );
    // at a constant 20 m/s the same measurements put the wheels 1 m short
    // and the rail under them elsewhere
    let (wrong, _) = estimate_rows(
        &set,
        &meas,
        &["--speed-profile", "constant:20"],
        "est_wrong",
    );
    let last = wrong.iter().rev().find(|r| r[1] == 0.0).unwrap();
    assert!((last[2] - 4.0).abs() < 0.01, "{last:?}");
    let rail_wrong = relative_rms(&wrong, 4, &truth, 7);
    let roughness_wrong = relative_rms(&wrong, 5, &truth, 3);
    assert!(
        rail_wrong > 10.0 * rail && roughness_wrong > 10.0 * roughness,
        "rail {rail_wrong} vs {rail}, roughness {roughness_wrong} vs {roughness}"
    );
}
