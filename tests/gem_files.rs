//! Issue 5, validation 6: a frame of the DEM oedometer exported by the `measure` coupler to GEM's
//! documented file schema (HDF5 and CSV) and read back gives the same forces as the in-process
//! inference of the `gem` actor in the same run, and a `gem` actor reading the file (`file:`)
//! publishes them too.
#![cfg(all(feature = "gem", feature = "dem"))]

use grainflow::{registry, run_scene, suites};
use grainflow_gem::{infer, Formulation, Friction, Options};
use grainflow_runtime::config::scene::Scene;
use grainflow_runtime::scheduler::RunOptions;
use std::path::{Path, PathBuf};

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gem_files_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The contact forces of `group` (a contact field of a run file) at each frame: (time, forces).
fn contact_forces(run: &Path, group: &str) -> Vec<(f64, Vec<[f64; 3]>)> {
    let f = hdf5::File::open(run).unwrap();
    let time: Vec<f64> = f.dataset("time").unwrap().read_raw().unwrap();
    let g = f.group(group).unwrap();
    let off: Vec<i64> = g.dataset("offset").unwrap().read_raw().unwrap();
    let cnt: Vec<i64> = g.dataset("count").unwrap().read_raw().unwrap();
    let force: Vec<f64> = g.dataset("force").unwrap().read_raw().unwrap();
    (0..time.len())
        .map(|k| {
            let (o, n) = (off[k] as usize, cnt[k] as usize);
            let v = (o..o + n)
                .map(|r| [force[3 * r], force[3 * r + 1], force[3 * r + 2]])
                .collect();
            (time[k], v)
        })
        .collect()
}

/// Largest |Δ| over all components relative to the largest |f|.
fn rel_diff(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    assert_eq!(a.len(), b.len());
    let fmax = a.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    let d = a
        .iter()
        .flatten()
        .zip(b.iter().flatten())
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    d / fmax
}

#[test]
fn exported_dem_frame_infers_the_same_forces() {
    let dir = scratch("oedo");
    let run = dir.join("run.h5");
    let frames = dir.join("frames");
    let csv = dir.join("csv");
    let opts = RunOptions {
        out: Some(run.clone()),
        ..Default::default()
    };
    let exp = |d: &Path, fmt: &str| {
        format!(
            "couplers[0].params.export={{dir: {}, format: {fmt}}}",
            d.display()
        )
    };
    let s = suites::run_embedded("gem_oedometer_2d", &[exp(&frames, "hdf5")], &opts).unwrap();
    assert!(s.checks.iter().all(|c| c.pass));
    suites::run_embedded(
        "gem_oedometer_2d",
        &[exp(&csv, "csv")],
        &RunOptions::default(),
    )
    .unwrap();
    let inferred = contact_forces(&run, "gem/forces");
    // The scene's gem parameters (static eq. 2.13, μ 0.5 between particles, 0 at the walls).
    let gem_opts = Options::new(
        Formulation::Static,
        Friction::Coulomb {
            particle: 0.5,
            wall: 0.0,
        },
    );
    let mut compared = 0;
    let mut k = 0;
    loop {
        let path = frames.join(format!("frame_{k:06}.h5"));
        if !path.exists() {
            break;
        }
        let fr = match grainflow_gem::h5::read_h5(&path) {
            Ok(fr) => fr,
            // Before the packing touches (t = 0) a frame has no contacts: nothing to infer.
            Err(e) if e.msg.contains("no contacts") => {
                k += 1;
                continue;
            }
            Err(e) => panic!("{e}"),
        };
        let t = fr.time.unwrap();
        // GEM publishes at the end of a 0.1 s window the forces of the measurement handed out
        // at its start.
        if let Some((_, in_process)) = inferred.iter().find(|(ti, _)| (ti - t - 0.1).abs() < 1e-9) {
            let inf = infer(&fr.measurement, &gem_opts).unwrap();
            if !inf.status.is_solved() {
                // Settling frames can be ill-posed (rattlers with one contact); the actor then
                // publishes no forces worth comparing.
                println!("frame {k} (t = {t} s): {}", inf.status);
                k += 1;
                continue;
            }
            let v = fr.measurement.validate().unwrap();
            let from_file: Vec<[f64; 3]> = (0..fr.measurement.contacts.len())
                .map(|c| v.global_force(&inf.forces, c))
                .collect();
            let d = rel_diff(in_process, &from_file);
            println!(
                "frame {k} (t = {t} s): {} contacts, max |Δf|/max|f| = {d:e}",
                from_file.len()
            );
            assert!(d <= 1e-12, "frame {k}: {d}");
            // The CSV export of the same frame reads back to the same measurement.
            let cdir = csv.join(format!("frame_{k:06}"));
            let back = grainflow_gem::csv::read_csv(
                grainflow_gem::Dim::Two,
                &cdir.join("particles.csv"),
                &cdir.join("contacts.csv"),
                None,
            )
            .unwrap();
            let mut m = fr.measurement.clone();
            m.gravity = [0.0; 3]; // not part of the CSV schema (zero here)
            assert_eq!(back, m, "frame {k}: CSV and HDF5 exports differ");
            compared += 1;
        }
        k += 1;
    }
    assert!(compared >= 5, "compared {compared} frames");
    // A gem actor reading the last compared frame's file publishes the same forces.
    let last = frames.join(format!("frame_{:06}", k - 2));
    let yaml = format!(
        "name: from_file\nschedule: {{ end_time: 0.1, max_window: 0.1, window: fixed }}\n\
         output: {{ interval: 0.1, fields: [gem.forces] }}\n\
         actors:\n  - name: gem\n    kind: gem\n    params: {{ formulation: static, mu_particle: 0.5, mu_wall: 0.0, file: {{ hdf5: {}.h5 }} }}\n",
        last.display()
    );
    let scene = Scene::from_yaml(&yaml, "from_file", &[]).unwrap();
    let run2 = dir.join("from_file.h5");
    run_scene(
        scene,
        &registry(),
        &dir,
        &RunOptions {
            out: Some(run2.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    let fr = grainflow_gem::h5::read_h5(&last.with_extension("h5")).unwrap();
    let t = fr.time.unwrap();
    let (_, in_process) = inferred
        .iter()
        .find(|(ti, _)| (ti - t - 0.1).abs() < 1e-9)
        .unwrap();
    let from_actor = contact_forces(&run2, "gem/forces");
    let (_, f_end) = from_actor.last().unwrap();
    let d = rel_diff(in_process, f_end);
    println!("gem actor with file input: max |Δf|/max|f| = {d:e}");
    assert!(d <= 1e-12);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A `file:` that does not exist or is inconsistent is a build error naming the `file` field.
#[test]
fn bad_measurement_file_is_a_located_build_error() {
    let dir = scratch("bad");
    let yaml = "name: bad\nschedule: { end_time: 0.1, max_window: 0.1 }\noutput: { fields: [] }\n\
                actors:\n  - name: gem\n    kind: gem\n    params: { file: { hdf5: missing.h5 } }\n";
    let scene = Scene::from_yaml(yaml, "bad.yaml", &[]).unwrap();
    let e = run_scene(scene, &registry(), &dir, &RunOptions::default())
        .expect_err("an error")
        .to_string();
    println!("{e}");
    assert!(e.contains("file") && e.contains("missing.h5"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
