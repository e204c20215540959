//! Host step time on the paper's own table (V = 20 m/s, two loads 1.8 m
//! apart, 32 steps per period of 1067 Hz, `--accuracy 1e-2`): the modal-tail
//! table against the uncompressed (version-1 layout, `--tail none`) table of
//! the same scenario, in one criterion run.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use railgreen_core::{HeapState, Kernel};
use railgreen_precompute::Track;
use railgreen_precompute::run::simulate::AlignedBytes;
use railgreen_precompute::table::build::build_table;
use railgreen_precompute::table::scenario::{Scenario, TailKind};
use std::hint::black_box;

fn paper_table(tail: TailKind) -> AlignedBytes {
    let mut s = Scenario::paper(20.0);
    s.accuracy = 1e-2;
    s.tail = tail;
    let (bytes, report) = build_table(&Track::paper(), &s, &|_, _, _| {}).expect("paper table");
    eprintln!("{tail:?}: {report}");
    AlignedBytes::new(&bytes)
}

fn paper_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper_step_v20");
    for (name, tail) in [
        ("uncompressed_v1", TailKind::None),
        ("modal_v2", TailKind::Modal),
    ] {
        let bytes = paper_table(tail);
        let table = bytes.table().expect("table");
        let kernel = Kernel::new(&table);
        let mut state = HeapState::new(&kernel);
        let mut view = state.view();
        let mut w = [0.0f32; 2];
        let mut j = 0u32;
        g.bench_function(BenchmarkId::new(name, table.n_lags()), |b| {
            b.iter(|| {
                j = j.wrapping_add(1);
                let p = (j as f32 * 0.2).cos();
                kernel
                    .step(&mut view, black_box(&[p, p]), &mut w)
                    .expect("finite");
                w[0]
            })
        });
    }
    g.finish();
}

criterion_group!(benches, paper_step);
criterion_main!(benches);
