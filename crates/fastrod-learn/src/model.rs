//! The trained model: network, scaling, basis and arm in one self-describing file.
//!
//! # The model file (`model.fastrod`)
//! A [safetensors](https://huggingface.co/docs/safetensors) file; in Python
//! `safetensors.torch.load_file("model.fastrod")` returns every tensor:
//!
//! | tensor | dtype, shape | meaning |
//! |---|---|---|
//! | `network.{0,2,4}.weight`, `network.{0,2,4}.bias` | F32 `(out, in)`, `(out)` | the layers of `nn.Sequential(Linear, SiLU, Linear, SiLU, Linear)` (strip `network.` for `load_state_dict`) |
//! | `input_mean`, `input_std` | F64 `(9·N_m)` | network input `u = (f − input_mean)/input_std` of the features `f` |
//! | `output_mean`, `output_std` | F64 `(P)` | coefficients `α = output_mean + output_std·y` of the network output `y` |
//! | `basis.<array>` | F64 | the arrays of the basis file (`basis.mean_kappa1`, `basis.components_kappa1`, `basis.columns_kappa`, …; `basis.process_*`: the coefficients' frame-to-frame statistics) |
//! | `prior.mean`, `prior.covariance` | F64 `(P)`, `(P, P)` | the Gaussian the training set's coefficients were drawn from: the prior of the MAP refinement (absent in files written before fastrod stored it) |
//!
//! `__metadata__` holds `format` (`fastrod-model`), `format_version`, `checksum`
//! (FNV-1a 64 over every tensor's name, dtype, shape and bytes, in name order: corruption
//! is detected on load) and `fastrod`, a JSON document with the arm description, the basis
//! (components, functions, explained variance), the architecture, the input conventions
//! (feature order `marker-major: x−x_base, d1, d3`, marker arc lengths, scaling), the
//! training settings (with the training set's marker noise, the stated noise of the MAP
//! refinement) and the final losses, and `prior` (its covariance kind) when the file has one.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use fastrod_core::objective::batched::{LinearPosture, LinearPostureScratch};
use fastrod_core::{
    Arm, GuessSession, InitialGuess, LinearStrainMap, MarkerFrame, Posture, Strain,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use serde::{Deserialize, Serialize};

use crate::LearnError;
use crate::basis::StrainBasis;
use crate::features::{FEATURE_ORDER, FEATURES_PER_MARKER, frame_features_into};
use crate::network::{InferenceNet, Mlp};

/// The `format` tag of a model file.
pub const MODEL_FORMAT: &str = "fastrod-model";
/// The version of the model file layout this crate writes and reads.
pub const MODEL_FORMAT_VERSION: u32 = 1;

/// Settings and results of the training run that produced a model (stored in the file).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainingSummary {
    /// Epochs run.
    pub epochs: usize,
    /// Samples per Adam step.
    pub batch_size: usize,
    /// Adam learning rate (the peak rate under a decaying schedule).
    pub learning_rate: f64,
    /// The learning-rate schedule (absent in files written before it existed: constant).
    #[serde(default)]
    pub lr_schedule: crate::train::LrSchedule,
    /// `η` of `J = U + η/2·Φ`.
    pub eta: f64,
    /// Seed of the kept network.
    pub seed: u64,
    /// Networks trained (the best by validation loss was kept).
    pub seeds: usize,
    /// Training samples.
    pub train_samples: usize,
    /// Validation samples.
    pub validation_samples: usize,
    /// The epoch kept (1-based; 0 = untrained).
    pub best_epoch: usize,
    /// Mean normalised loss `J/(η·N_m)` over the validation set at the kept epoch.
    pub validation_loss: f64,
    /// Mean normalised loss of the last epoch's training steps.
    pub train_loss: f64,
    /// Mean normalised loss at the true coefficients of the validation samples (the noise
    /// floor).
    pub noise_floor: f64,
    /// Marker noise of the training set: position (fraction of L), angle (rad).
    pub noise: [f64; 2],
}

#[derive(Serialize, Deserialize)]
struct ComponentMeta {
    component: String,
    functions: usize,
    explained_variance: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
struct Meta {
    format_version: u32,
    arm: serde_json::Value,
    basis: BasisMeta,
    architecture: Architecture,
    features: FeatureMeta,
    training: TrainingSummary,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    prior: Option<PriorMeta>,
}

#[derive(Serialize, Deserialize)]
struct PriorMeta {
    covariance: String,
    form: String,
}

/// The coefficient prior stored with a model: the Gaussian `N(mean, covariance)` its
/// training set's coefficients were drawn from.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelPrior {
    /// `μ` (`P`).
    pub mean: Vec<f64>,
    /// `Σ`, row-major `P × P`.
    pub covariance: Vec<f64>,
    /// Whether the training set drew the coefficients independently or jointly.
    pub covariance_kind: crate::sample::Covariance,
}

#[derive(Serialize, Deserialize)]
struct BasisMeta {
    parameters: usize,
    frames: usize,
    components: Vec<ComponentMeta>,
    form: String,
}

#[derive(Serialize, Deserialize)]
struct Architecture {
    sizes: Vec<usize>,
    activation: String,
    dtype: String,
    layout: String,
}

#[derive(Serialize, Deserialize)]
struct FeatureMeta {
    order: String,
    per_marker: usize,
    marker_s: Vec<f64>,
    input_scaling: String,
    output_scaling: String,
}

/// A trained network and everything needed to run it: the arm, the basis, the input and
/// output scaling.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    basis: StrainBasis,
    net: Mlp<f32>,
    /// `net` laid out for batch-1 inference.
    fast: InferenceNet<f32>,
    /// The network output `y` → strains → posture, with the output scaling folded into
    /// the basis (`ε = (ε̄ + A·output_mean) + (A·diag(output_std))·y`).
    posture: LinearPosture,
    input_mean: Vec<f64>,
    input_std: Vec<f64>,
    output_mean: Vec<f64>,
    output_std: Vec<f64>,
    training: TrainingSummary,
    prior: Option<ModelPrior>,
}

/// Per-thread buffers of [`Model::coefficients_into`] and [`Model::reconstruct_into`].
#[derive(Clone, Debug)]
pub struct Scratch {
    features: Vec<f64>,
    input: Vec<f32>,
    buffers: [Vec<f32>; 2],
    output: Vec<f32>,
    /// `output` widened.
    output64: Vec<f64>,
    fused: LinearPostureScratch,
    /// The coefficients of the last [`Model::reconstruct_into`].
    pub coefficients: Vec<f64>,
    /// The strains of the last [`Model::reconstruct_into`].
    pub strain: Strain,
    /// The posture of the last [`Model::reconstruct_into`].
    pub posture: Posture,
}

impl Model {
    /// An untrained model: PyTorch-default weights (seeded), identity input scaling and
    /// the output scaled by the basis' coefficient distribution. `hidden` defaults to the
    /// arm's `reconstruction.hidden_layers`.
    ///
    /// # Errors
    /// [`LearnError::Option`] for a zero hidden width.
    pub fn new(
        basis: StrainBasis,
        hidden: Option<&[usize]>,
        seed: u64,
    ) -> Result<Model, LearnError> {
        let arm = basis.arm();
        let hidden = hidden
            .map(<[usize]>::to_vec)
            .unwrap_or_else(|| arm.spec().reconstruction.hidden_layers.clone());
        if hidden.contains(&0) {
            return Err(LearnError::Option {
                option: "TrainOptions::hidden",
                problem: format!("{hidden:?} has a zero width; give positive layer widths"),
            });
        }
        if basis.parameters() == 0 {
            return Err(LearnError::Option {
                option: "BasisOptions::components",
                problem: "leaves the basis without coefficients; keep at least one function".into(),
            });
        }
        let inputs = FEATURES_PER_MARKER * arm.marker_count();
        let mut sizes = vec![inputs];
        sizes.extend(&hidden);
        sizes.push(basis.parameters());
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let net = Mlp::pytorch_default(&sizes, &mut rng);
        let output_mean = basis.coefficient_mean().to_vec();
        let output_std: Vec<f64> = basis
            .coefficient_std()
            .iter()
            .map(|s| if *s > 0.0 { *s } else { 1.0 })
            .collect();
        Ok(Model {
            posture: output_posture(&basis, &output_mean, &output_std),
            basis,
            fast: InferenceNet::new(&net),
            net,
            input_mean: vec![0.0; inputs],
            input_std: vec![1.0; inputs],
            output_mean,
            output_std,
            training: TrainingSummary::default(),
            prior: None,
        })
    }

    /// The arm the model was trained for.
    #[must_use]
    pub fn arm(&self) -> &Arm {
        self.basis.arm()
    }

    /// The strain basis the network outputs coefficients of.
    #[must_use]
    pub fn basis(&self) -> &StrainBasis {
        &self.basis
    }

    /// The network (f32, PyTorch layout).
    #[must_use]
    pub fn network(&self) -> &Mlp<f32> {
        &self.net
    }

    pub(crate) fn set_network(&mut self, net: Mlp<f32>) {
        self.fast = InferenceNet::new(&net);
        self.net = net;
    }

    /// Input scaling `(mean, std)` per feature.
    #[must_use]
    pub fn input_scaling(&self) -> (&[f64], &[f64]) {
        (&self.input_mean, &self.input_std)
    }

    /// Output scaling `(mean, std)` per coefficient.
    #[must_use]
    pub fn output_scaling(&self) -> (&[f64], &[f64]) {
        (&self.output_mean, &self.output_std)
    }

    pub(crate) fn set_input_scaling(&mut self, mean: Vec<f64>, std: Vec<f64>) {
        self.input_mean = mean;
        self.input_std = std;
    }

    /// Settings and losses of the training run.
    #[must_use]
    pub fn training(&self) -> &TrainingSummary {
        &self.training
    }

    pub(crate) fn set_training(&mut self, t: TrainingSummary) {
        self.training = t;
    }

    /// The coefficient prior: the Gaussian its training set was drawn from (`None` for
    /// an untrained model and for files written before fastrod stored it).
    #[must_use]
    pub fn prior(&self) -> Option<&ModelPrior> {
        self.prior.as_ref()
    }

    /// Sets (or removes) the coefficient prior.
    ///
    /// # Panics
    /// If the prior has another number of coefficients than the model.
    pub fn set_prior(&mut self, prior: Option<ModelPrior>) {
        if let Some(p) = &prior {
            let n = self.parameters();
            assert!(
                p.mean.len() == n && p.covariance.len() == n * n,
                "a prior of {} coefficients for a model of {n}",
                p.mean.len()
            );
        }
        self.prior = prior;
    }

    /// The stated marker noise: the noise of the training set the model was trained on
    /// (position `σ_p` as a fraction of L, angle `σ_a` in rad).
    #[must_use]
    pub fn noise(&self) -> fastrod_core::MarkerNoise {
        fastrod_core::MarkerNoise {
            position: self.training.noise[0],
            angle: self.training.noise[1],
        }
    }

    /// Number of network inputs `9·N_m`.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.net.inputs()
    }

    /// Number of coefficients `P`.
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.net.outputs()
    }

    /// Buffers for one thread.
    #[must_use]
    pub fn scratch(&self) -> Scratch {
        let n = self.arm().elements();
        Scratch {
            features: vec![0.0; self.inputs()],
            input: vec![0.0; self.inputs()],
            buffers: [vec![0.0; self.net.widest()], vec![0.0; self.net.widest()]],
            output: vec![0.0; self.parameters()],
            output64: vec![0.0; self.parameters()],
            fused: self.posture.scratch(),
            coefficients: vec![0.0; self.parameters()],
            strain: Strain::straight(n),
            posture: Posture::new(n),
        }
    }

    /// Network forward: a marker frame → basis coefficients `α` (P values into `out`).
    /// Allocation-free.
    ///
    /// ```text
    /// f = features(frame) (docs/conventions.md §5),  u = (f − input_mean)/input_std,
    /// y = MLP(u),                            α = output_mean + output_std·y
    /// ```
    /// **Contract:** every marker of `frame` must be valid (the network takes every
    /// marker; occluded frames are the caller's to handle), and the frame must have been
    /// checked for the model's arm ([`Model::check_frame`]); invalid markers are not
    /// looked at here.
    ///
    /// # Panics
    /// If the frame has another number of markers, or `out` another length than `P`.
    pub fn coefficients_into(&self, frame: &MarkerFrame, scratch: &mut Scratch, out: &mut [f64]) {
        self.network_into(frame, scratch);
        for (((a, y), m), s) in out
            .iter_mut()
            .zip(&scratch.output)
            .zip(&self.output_mean)
            .zip(&self.output_std)
        {
            *a = m + s * f64::from(*y);
        }
    }

    /// Features, input scaling and the network, into `scratch.output`.
    fn network_into(&self, frame: &MarkerFrame, scratch: &mut Scratch) {
        debug_assert!(
            frame.valid.iter().all(|v| *v),
            "coefficients_into needs every marker valid"
        );
        frame_features_into(self.arm().base().position, frame, &mut scratch.features);
        for (((u, f), m), s) in scratch
            .input
            .iter_mut()
            .zip(&scratch.features)
            .zip(&self.input_mean)
            .zip(&self.input_std)
        {
            *u = ((f - m) / s) as f32;
        }
        self.fast
            .forward(&scratch.input, &mut scratch.buffers, &mut scratch.output);
    }

    /// Network → coefficients → strains → posture, into `scratch.coefficients`,
    /// `scratch.strain` and `scratch.posture`. Allocation-free; same contract as
    /// [`coefficients_into`](Self::coefficients_into).
    ///
    /// ```text
    /// ε = (ε̄ + A·output_mean) + (A·diag(output_std))·y     (the scaling folded into the basis)
    /// ```
    /// then the posture by [`LinearPosture`] (the element-independent rotation steps four
    /// elements at a time, then the recursion).
    pub fn reconstruct_into(&self, frame: &MarkerFrame, scratch: &mut Scratch) {
        let mut coefficients = std::mem::take(&mut scratch.coefficients);
        let mut strain = std::mem::take(&mut scratch.strain);
        let mut posture = std::mem::take(&mut scratch.posture);
        self.reconstruct_parts_into(frame, scratch, &mut coefficients, &mut strain, &mut posture);
        scratch.coefficients = coefficients;
        scratch.strain = strain;
        scratch.posture = posture;
    }

    /// [`reconstruct_into`](Self::reconstruct_into) into the caller's buffers (`P`
    /// coefficients, the arm's strain and posture layout). Allocation-free.
    ///
    /// # Panics
    /// If a buffer has another size than the model's.
    pub fn reconstruct_parts_into(
        &self,
        frame: &MarkerFrame,
        scratch: &mut Scratch,
        coefficients: &mut [f64],
        strain: &mut Strain,
        posture: &mut Posture,
    ) {
        assert_eq!(
            coefficients.len(),
            self.parameters(),
            "one coefficient per basis function"
        );
        self.network_into(frame, scratch);
        for ((((a, w), y), m), s) in coefficients
            .iter_mut()
            .zip(scratch.output64.iter_mut())
            .zip(&scratch.output)
            .zip(&self.output_mean)
            .zip(&self.output_std)
        {
            *w = f64::from(*y);
            *a = m + s * *w;
        }
        self.posture
            .integrate_into(&scratch.output64, strain, posture, &mut scratch.fused);
    }

    /// Checks a frame for the network: the arm's marker count, finite, orthonormal, and
    /// every marker valid.
    ///
    /// # Errors
    /// [`fastrod_core::FrameError`] naming the marker.
    pub fn check_frame(&self, frame: &MarkerFrame) -> Result<(), fastrod_core::FrameError> {
        frame.check_for(self.arm())
    }

    /// Refuses a recording made for another arm or marker layout, saying which: the marker
    /// count, a marker's arc length (to 1e-9 m), or — when the recording names its arm —
    /// the first difference between the rods.
    ///
    /// # Errors
    /// [`LearnError::ArmMismatch`].
    pub fn check_recording(&self, marker_s: &[f64], arm: Option<&Arm>) -> Result<(), LearnError> {
        let ours = self.arm().marker_arc_lengths();
        let mismatch = |difference: String| LearnError::ArmMismatch {
            model_arm: self.arm().name().to_string(),
            difference,
        };
        if marker_s.len() != ours.len() {
            return Err(mismatch(format!(
                "has {} markers and the model's arm {}",
                marker_s.len(),
                ours.len()
            )));
        }
        if let Some(m) = (0..ours.len()).find(|&m| (marker_s[m] - ours[m]).abs() > 1e-9) {
            return Err(mismatch(format!(
                "has marker {m} at s = {} m and the model's arm at s = {} m",
                marker_s[m], ours[m]
            )));
        }
        if let Some(a) = arm
            && let Some(d) = self.arm().difference(a)
        {
            return Err(mismatch(format!(
                "was made for the arm `{}`, which differs: {d}",
                a.name()
            )));
        }
        Ok(())
    }

    /// Writes the model file (see the [module documentation](self)).
    ///
    /// # Errors
    /// [`LearnError::Model`] when the file cannot be written.
    pub fn save(&self, path: &Path) -> Result<(), LearnError> {
        let p = path.display().to_string();
        let bytes = self.to_bytes().map_err(|problem| LearnError::Model {
            path: p.clone(),
            problem,
        })?;
        // whole or not at all (an interrupted `train` leaves no model file)
        fastrod_io::atomic::write_bytes(path, &bytes).map_err(|e| LearnError::Model {
            path: p,
            problem: format!("cannot write it: {}", e.into_io()),
        })
    }

    /// Reads and checks a model file: format and version, checksum, metadata, tensor
    /// shapes against the architecture, the embedded arm and basis.
    ///
    /// # Errors
    /// [`LearnError::Model`] saying what is wrong (truncated, corrupted, another format or
    /// version, inconsistent).
    pub fn load(path: &Path) -> Result<Model, LearnError> {
        let p = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| LearnError::Model {
            path: p.clone(),
            problem: format!("cannot read it: {e}"),
        })?;
        Model::from_bytes(&bytes).map_err(|problem| LearnError::Model { path: p, problem })
    }

    fn tensors(&self) -> Vec<(String, Dtype, Vec<usize>, Vec<u8>)> {
        fn f64s(v: &[f64]) -> Vec<u8> {
            v.iter().flat_map(|x| x.to_le_bytes()).collect()
        }
        let mut t = Vec::new();
        for l in 0..self.net.layers() {
            let (w, b) = self.net.layer(l);
            let (i, o) = (self.net.sizes()[l], self.net.sizes()[l + 1]);
            t.push((
                format!("network.{}.weight", 2 * l),
                Dtype::F32,
                vec![o, i],
                w.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ));
            t.push((
                format!("network.{}.bias", 2 * l),
                Dtype::F32,
                vec![o],
                b.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ));
        }
        let n_in = self.input_mean.len();
        let p = self.output_mean.len();
        t.push((
            "input_mean".into(),
            Dtype::F64,
            vec![n_in],
            f64s(&self.input_mean),
        ));
        t.push((
            "input_std".into(),
            Dtype::F64,
            vec![n_in],
            f64s(&self.input_std),
        ));
        t.push((
            "output_mean".into(),
            Dtype::F64,
            vec![p],
            f64s(&self.output_mean),
        ));
        t.push((
            "output_std".into(),
            Dtype::F64,
            vec![p],
            f64s(&self.output_std),
        ));
        for a in self.basis.arrays() {
            t.push((
                format!("basis.{}", a.name),
                Dtype::F64,
                a.shape,
                f64s(&a.data),
            ));
        }
        if let Some(prior) = &self.prior {
            t.push(("prior.mean".into(), Dtype::F64, vec![p], f64s(&prior.mean)));
            t.push((
                "prior.covariance".into(),
                Dtype::F64,
                vec![p, p],
                f64s(&prior.covariance),
            ));
        }
        t.sort_by(|a, b| a.0.cmp(&b.0));
        t
    }

    fn meta(&self) -> Meta {
        let arm = self.arm();
        Meta {
            format_version: MODEL_FORMAT_VERSION,
            arm: serde_json::from_str(&arm.to_json_string()).expect("the arm serialises"),
            basis: BasisMeta {
                parameters: self.basis.parameters(),
                frames: self.basis.frames(),
                components: self
                    .basis
                    .components()
                    .iter()
                    .map(|c| ComponentMeta {
                        component: c.component.name().into(),
                        functions: c.functions.len(),
                        explained_variance: c.explained().to_vec(),
                    })
                    .collect(),
                form: "ε_i(s) = mean_i(s) + std_i(s)·Σ_j α_ij φ_ij(s); coefficients component by component".into(),
            },
            architecture: Architecture {
                sizes: self.net.sizes().to_vec(),
                activation: "silu".into(),
                dtype: "F32".into(),
                layout: "nn.Sequential(Linear, SiLU, …, Linear); weight (out, in)".into(),
            },
            features: FeatureMeta {
                order: FEATURE_ORDER.into(),
                per_marker: FEATURES_PER_MARKER,
                marker_s: arm.marker_arc_lengths().to_vec(),
                input_scaling: "u = (f − input_mean)/input_std".into(),
                output_scaling: "α = output_mean + output_std·y".into(),
            },
            training: self.training.clone(),
            prior: self.prior.as_ref().map(|p| PriorMeta {
                covariance: p.covariance_kind.name().into(),
                form: "α ~ N(prior.mean, prior.covariance): the training set's coefficient distribution".into(),
            }),
        }
    }

    fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let tensors = self.tensors();
        let checksum = checksum(
            tensors
                .iter()
                .map(|(n, d, s, b)| (n.as_str(), *d, s.as_slice(), b.as_slice())),
        );
        let mut md = HashMap::new();
        md.insert("format".to_string(), MODEL_FORMAT.to_string());
        md.insert(
            "format_version".to_string(),
            MODEL_FORMAT_VERSION.to_string(),
        );
        md.insert("checksum".to_string(), checksum);
        md.insert(
            "fastrod".to_string(),
            serde_json::to_string(&self.meta()).map_err(|e| e.to_string())?,
        );
        let views: Vec<(String, TensorView<'_>)> = tensors
            .iter()
            .map(|(n, d, s, b)| {
                TensorView::new(*d, s.clone(), b)
                    .map(|v| (n.clone(), v))
                    .map_err(|e| e.to_string())
            })
            .collect::<Result<_, _>>()?;
        safetensors::serialize(views, Some(md)).map_err(|e| e.to_string())
    }

    fn from_bytes(bytes: &[u8]) -> Result<Model, String> {
        let st = SafeTensors::deserialize(bytes).map_err(|e| {
            format!("it is not a complete safetensors file ({e}); was it written completely?")
        })?;
        let (_, header) = SafeTensors::read_metadata(bytes)
            .map_err(|e| format!("its safetensors header cannot be read ({e})"))?;
        let md = header
            .metadata()
            .clone()
            .ok_or("it has no `__metadata__`; it is a safetensors file but not a fastrod model")?;
        match md.get("format") {
            Some(f) if f == MODEL_FORMAT => {}
            Some(f) => return Err(format!("its format is `{f}`, not `{MODEL_FORMAT}`")),
            None => return Err("its metadata has no `format`; it is not a fastrod model".into()),
        }
        let version = md
            .get("format_version")
            .ok_or("its metadata has no `format_version`")?;
        if version != &MODEL_FORMAT_VERSION.to_string() {
            return Err(format!(
                "it has format version {version}, this fastrod reads version {MODEL_FORMAT_VERSION}; retrain the model or use the fastrod that wrote it"
            ));
        }
        let mut names: Vec<String> = st.names().into_iter().map(String::from).collect();
        names.sort();
        let views: Vec<(String, TensorView<'_>)> = names
            .iter()
            .map(|n| {
                st.tensor(n)
                    .map(|v| (n.clone(), v))
                    .map_err(|e| e.to_string())
            })
            .collect::<Result<_, _>>()?;
        let sum = checksum(
            views
                .iter()
                .map(|(n, v)| (n.as_str(), v.dtype(), v.shape(), v.data())),
        );
        match md.get("checksum") {
            Some(c) if *c == sum => {}
            Some(c) => {
                return Err(format!(
                    "its tensors are corrupted (checksum {sum}, the file says {c}); copy or retrain the model"
                ));
            }
            None => return Err("its metadata has no `checksum`".into()),
        }
        let meta: Meta = serde_json::from_str(
            md.get("fastrod")
                .ok_or("its metadata has no `fastrod` description")?,
        )
        .map_err(|e| format!("its `fastrod` metadata is invalid: {e}"))?;
        let arm = Arm::from_json_str(&meta.arm.to_string())
            .map_err(|e| format!("its embedded arm is invalid: {e}"))?;
        let get_f64 = |name: &str| -> Option<(Vec<usize>, Vec<f64>)> {
            let v = st.tensor(name).ok()?;
            if v.dtype() != Dtype::F64 {
                return None;
            }
            Some((
                v.shape().to_vec(),
                v.data()
                    .chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                    .collect(),
            ))
        };
        let basis =
            StrainBasis::from_arrays(arm, "model", &|n: &str| get_f64(&format!("basis.{n}")))
                .map_err(|e| format!("its basis is invalid: {e}"))?;
        let sizes = meta.architecture.sizes.clone();
        if sizes.len() < 2
            || sizes[0] != FEATURES_PER_MARKER * basis.arm().marker_count()
            || *sizes.last().expect("≥ 2") != basis.parameters()
        {
            return Err(format!(
                "its architecture {sizes:?} does not fit {} markers and {} coefficients",
                basis.arm().marker_count(),
                basis.parameters()
            ));
        }
        let mut params = Vec::new();
        for l in 0..sizes.len() - 1 {
            for (kind, shape) in [
                ("weight", vec![sizes[l + 1], sizes[l]]),
                ("bias", vec![sizes[l + 1]]),
            ] {
                let name = format!("network.{}.{kind}", 2 * l);
                let v = st
                    .tensor(&name)
                    .map_err(|_| format!("tensor `{name}` is missing"))?;
                if v.dtype() != Dtype::F32 || v.shape() != shape.as_slice() {
                    return Err(format!(
                        "tensor `{name}` is {:?} {:?}, expected F32 {shape:?}",
                        v.dtype(),
                        v.shape()
                    ));
                }
                params.extend(
                    v.data()
                        .chunks_exact(4)
                        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))),
                );
            }
        }
        let net = Mlp::from_params(&sizes, params)?;
        let vector = |name: &str, len: usize| -> Result<Vec<f64>, String> {
            match get_f64(name) {
                Some((s, d)) if s == [len] && d.iter().all(|v| v.is_finite()) => Ok(d),
                Some((s, _)) if s != [len] => {
                    Err(format!("tensor `{name}` has shape {s:?}, expected [{len}]"))
                }
                Some(_) => Err(format!("tensor `{name}` holds NaN or infinity")),
                None => Err(format!("F64 tensor `{name}` is missing")),
            }
        };
        let input_mean = vector("input_mean", sizes[0])?;
        let input_std = vector("input_std", sizes[0])?;
        let p = basis.parameters();
        let output_mean = vector("output_mean", p)?;
        let output_std = vector("output_std", p)?;
        if input_std.iter().any(|s| *s <= 0.0) {
            return Err("tensor `input_std` has non-positive entries".into());
        }
        if net.params().iter().any(|v| !v.is_finite()) {
            return Err("the network weights hold NaN or infinity".into());
        }
        let prior = match &meta.prior {
            None => None,
            Some(pm) => {
                let mean = vector("prior.mean", p)?;
                let covariance = match get_f64("prior.covariance") {
                    Some((s, d)) if s == [p, p] && d.iter().all(|v| v.is_finite()) => d,
                    Some((s, _)) if s != [p, p] => {
                        return Err(format!(
                            "tensor `prior.covariance` has shape {s:?}, expected [{p}, {p}]"
                        ));
                    }
                    Some(_) => return Err("tensor `prior.covariance` holds NaN or infinity".into()),
                    None => return Err("F64 tensor `prior.covariance` is missing".into()),
                };
                let covariance_kind = match pm.covariance.as_str() {
                    "full" => crate::sample::Covariance::Full,
                    "diagonal" => crate::sample::Covariance::Diagonal,
                    other => {
                        return Err(format!(
                            "its prior's covariance kind is `{other}`, not `diagonal` or `full`"
                        ));
                    }
                };
                Some(ModelPrior {
                    mean,
                    covariance,
                    covariance_kind,
                })
            }
        };
        Ok(Model {
            posture: output_posture(&basis, &output_mean, &output_std),
            basis,
            fast: InferenceNet::new(&net),
            net,
            input_mean,
            input_std,
            output_mean,
            output_std,
            training: meta.training,
            prior,
        })
    }
}

/// The network of a trained model as the starting guess of the solvers: marker poses →
/// coefficients of its basis (`fastrod-solve`'s reconstructor refines them).
impl InitialGuess for Model {
    fn arm(&self) -> &Arm {
        Model::arm(self)
    }

    fn map(&self) -> &LinearStrainMap {
        self.basis().map()
    }

    fn session(self: Arc<Self>) -> Box<dyn GuessSession> {
        let scratch = self.scratch();
        Box::new(ModelSession {
            model: self,
            scratch,
        })
    }
}

/// One thread's use of a shared model: the model and its scratch buffers.
struct ModelSession {
    model: Arc<Model>,
    scratch: Scratch,
}

impl GuessSession for ModelSession {
    fn coefficients_into(&mut self, frame: &MarkerFrame, out: &mut [f64]) {
        self.model.coefficients_into(frame, &mut self.scratch, out);
    }

    /// The fused network → strains → posture kernel
    /// ([`Model::reconstruct_parts_into`]).
    fn reconstruct_into(
        &mut self,
        frame: &MarkerFrame,
        _arm: &Arm,
        _map: &LinearStrainMap,
        coefficients: &mut [f64],
        strain: &mut Strain,
        posture: &mut Posture,
    ) {
        self.model
            .reconstruct_parts_into(frame, &mut self.scratch, coefficients, strain, posture);
    }
}

/// The strains as a linear map of the network output `y`:
/// ```text
/// ε = ε̄ + A·α,  α = m + s ⊙ y   ⇒   ε = (ε̄ + A·m) + (A·diag(s))·y
/// ```
fn output_posture(basis: &StrainBasis, mean: &[f64], std: &[f64]) -> LinearPosture {
    let map = basis.map();
    let columns: Vec<Strain> = (0..map.parameters())
        .map(|j| {
            let mut col = map.column(j);
            for v in col.kappa.iter_mut().chain(col.nu.iter_mut()) {
                *v *= std[j];
            }
            col
        })
        .collect();
    let folded =
        LinearStrainMap::new(map.apply(mean), &columns).expect("a finite map on the arm's grid");
    LinearPosture::new(basis.arm(), &folded)
}

/// FNV-1a (64 bit) over each tensor's name, dtype, shape and bytes, as `fnv1a64:<hex>`.
fn checksum<'a>(tensors: impl Iterator<Item = (&'a str, Dtype, &'a [usize], &'a [u8])>) -> String {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut h = OFFSET;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(PRIME);
        }
    };
    for (name, dtype, shape, data) in tensors {
        eat(name.as_bytes());
        eat(&[0]);
        eat(format!("{dtype:?}").as_bytes());
        for s in shape {
            eat(&(*s as u64).to_le_bytes());
        }
        eat(data);
    }
    format!("fnv1a64:{h:016x}")
}
