//! Fuzz target: the command line's spec parsers (`--load`, `--speed-profile`,
//! `--roughness`, `--loads`, `--speeds`, `--source`, `--standstill-below`, the
//! numeric flags) on arbitrary text: a value or a usage error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

const FLAGS: [(&str, &str); 9] = [
    ("simulate", "--load"),
    ("simulate", "--speed-profile"),
    ("simulate", "--standstill-below"),
    ("interact", "--roughness"),
    ("precompute", "--loads"),
    ("precompute", "--speeds"),
    ("precompute", "--speed"),
    ("precompute", "--frequency"),
    ("receptance", "--source"),
];

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    let Ok(value) = std::str::from_utf8(rest) else {
        return;
    };
    // no file reads: a spec naming a file is kept for later by the parsers
    let (command, flag) = FLAGS[usize::from(which) % FLAGS.len()];
    let _ = railgreen_cli::command().try_get_matches_from([
        "railgreen",
        command,
        &format!("{flag}={value}"),
    ]);
});
