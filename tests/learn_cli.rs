//! `fastrod reduce`, `sample` and `train`, run for real on small synthetic BR2 data.

mod common;
use common::*;

use fastrod_core::Arm;
use fastrod_learn::synthetic::br2_like;
use fastrod_learn::{Model, StrainBasis, TrainingSet};

#[test]
fn reduce_sample_train_pipeline() {
    let dir = tempfile::tempdir().unwrap();
    let p = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let arm = Arm::preset("br2").unwrap();
    br2_like(&arm, 6, 12, 3)
        .write_npz(dir.path().join("ds.npz").as_path())
        .unwrap();

    let o = fastrod(&[
        "reduce",
        &p("ds.npz"),
        "--components",
        "3",
        "--every",
        "2",
        "--out",
        &p("basis.npz"),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let table = text(&o.stdout);
    assert!(
        table.contains("kappa2") && table.contains("explained variance"),
        "{table}"
    );
    let basis = StrainBasis::read_npz(&dir.path().join("basis.npz")).unwrap();
    assert_eq!((basis.parameters(), basis.frames()), (9, 36));

    let o = fastrod(&[
        "sample",
        &p("basis.npz"),
        "--count",
        "600",
        "--seed",
        "5",
        "--quiet",
        "--out",
        &p("training.npz"),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let set = TrainingSet::read_npz(&dir.path().join("training.npz")).unwrap();
    assert_eq!(set.len(), 600);

    let o = fastrod(&[
        "train",
        &p("training.npz"),
        "--epochs",
        "2",
        "--seeds",
        "2",
        "--quiet",
        "--out",
        &p("model.fastrod"),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("noise floor"),
        "{}",
        text(&o.stdout)
    );
    let model = Model::load(&dir.path().join("model.fastrod")).unwrap();
    assert_eq!(model.training().epochs, 2);
    assert_eq!(model.training().seeds, 2);
    for ext in ["png", "svg"] {
        assert!(dir.path().join(format!("model-losses.{ext}")).exists());
    }
}

#[test]
fn bad_input_gives_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let arm = Arm::preset("br2").unwrap();
    br2_like(&arm, 1, 3, 3)
        .write_npz(dir.path().join("tiny.npz").as_path())
        .unwrap();
    let o = fastrod(&[
        "reduce",
        &p("tiny.npz"),
        "--components",
        "3",
        "--out",
        &p("b.npz"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(
        e.contains("3 frames") && e.contains("ask for fewer components"),
        "{e}"
    );

    let o = fastrod(&[
        "reduce",
        &p("tiny.npz"),
        "--components",
        "2,x",
        "--out",
        &p("b.npz"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("--components"),
        "{}",
        text(&o.stderr)
    );

    std::fs::write(dir.path().join("junk.fastrod"), b"junk").unwrap();
    let o = fastrod(&["sample", &p("junk.fastrod"), "--out", &p("t.npz")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("cannot read the basis"),
        "{}",
        text(&o.stderr)
    );
}
