//! The demonstration chain on the shipped 544 trials: load, Table I, demo buffer.
//! Issue 3 asks for the whole chain in well under a second in a release build.

use criterion::{criterion_group, criterion_main, Criterion};
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::demo;
use std::hint::black_box;

fn chain(c: &mut Criterion) {
    let preset = Preset::shipped("paper").unwrap();
    let set = demo::shipped_trials().unwrap();
    let speed = preset.demo.normalised_speed;
    let mut group = c.benchmark_group("demos");
    group.sample_size(20);
    group.bench_function("load shipped 544 trials", |b| {
        b.iter(|| demo::shipped_trials().unwrap())
    });
    group.bench_function("table one (normalise 544)", |b| {
        b.iter(|| demo::table_one(black_box(&set), speed).unwrap())
    });
    group.bench_function("build demo buffer (544 trials)", |b| {
        b.iter(|| demo::build(black_box(&set), &preset))
    });
    let transitions = demo::build(&set, &preset).transitions;
    group.bench_function("encode + decode binary buffer", |b| {
        b.iter(|| {
            let bytes = demo::encode_transitions(black_box(&transitions));
            demo::decode_transitions(&bytes, "bench").unwrap()
        })
    });
    group.bench_function("whole chain: load, table one, build", |b| {
        b.iter(|| {
            let set = demo::shipped_trials().unwrap();
            let table = demo::table_one(&set, speed).unwrap();
            let built = demo::build(&set, &preset);
            (table.trials, built.transitions.len())
        })
    });
    group.finish();
}

criterion_group!(benches, chain);
criterion_main!(benches);
