//! A small safe wrapper over MuJoCo 2.2.2: an owned [`Model`] and [`Data`],
//! each freed on drop. The only module of the crate with `unsafe`.
//!
//! Safety rests on three invariants kept here: the pointers are non-null and
//! owned; a model's sizes never change after loading (only `eq_active` is
//! written); and every call that hands a model and a data to MuJoCo first
//! checks that the data was made for that very model (ids, not addresses,
//! so a freed and reallocated model cannot pass).
//!
//! In 2.2.2 `eq_active` lives in `mjModel` (it moved to `mjData` in 3.0), so
//! switching a weld off mutates the model and `mj_resetData` does not undo
//! it: each thread needs its own [`Model`].
#![allow(unsafe_code)]

use std::ffi::{CStr, CString, c_char, c_int};
use std::fmt;
use std::path::Path;
use std::ptr::NonNull;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, Once};

#[allow(
    non_upper_case_globals,
    non_camel_case_types,
    non_snake_case,
    dead_code,
    unused_imports,
    clippy::all
)]
mod ffi {
    include!(concat!(env!("OUT_DIR"), "/mujoco.rs"));
}

/// Size of the loader's error buffer (MuJoCo's own examples use 1000).
const ERROR_BUFFER: usize = 1000;

/// Name under which a model given as a string is placed in the virtual file
/// system for the loader.
const VFS_NAME: &CStr = c"model.xml";

/// Why a MuJoCo operation failed.
#[derive(Debug, Clone, PartialEq)]
pub enum MujocoError {
    /// The XML loader rejected the model; its message.
    Load(String),
    /// A path or XML text that cannot be handed to C (interior NUL, not UTF-8).
    InvalidInput(&'static str),
    /// MuJoCo could not allocate a model or data.
    OutOfMemory,
    /// A [`Data`] was used with a [`Model`] it was not made for.
    ModelMismatch,
    /// An index past the model's count of that kind of element.
    NoSuchElement { kind: &'static str, index: usize },
    /// MuJoCo raised a simulation warning during a step (it resets the state
    /// itself on bad numbers, so the state after it is meaningless).
    Unstable { warning: Warning, time: f64 },
}

impl fmt::Display for MujocoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MujocoError::Load(text) => write!(f, "MuJoCo could not load the model: {text}"),
            MujocoError::InvalidInput(what) => write!(f, "cannot pass to MuJoCo: {what}"),
            MujocoError::OutOfMemory => f.write_str("MuJoCo could not allocate"),
            MujocoError::ModelMismatch => f.write_str("data used with a model it was not made for"),
            MujocoError::NoSuchElement { kind, index } => {
                write!(f, "the model has no {kind} with index {index}")
            }
            MujocoError::Unstable { warning, time } => {
                write!(f, "simulation unstable at t = {time} s: {warning}")
            }
        }
    }
}

impl std::error::Error for MujocoError {}

/// MuJoCo's simulation warnings (`mjtWarning`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Warning {
    /// (Near) singular inertia matrix.
    Inertia,
    /// Contact list full (`nconmax`).
    ContactFull,
    /// Constraint rows full (`njmax`).
    ConstraintFull,
    /// Visual geometry list full.
    VisualGeomFull,
    /// NaN, infinity or a huge value in the positions.
    BadQpos,
    /// ... in the velocities.
    BadQvel,
    /// ... in the accelerations.
    BadQacc,
    /// ... in the controls.
    BadCtrl,
}

impl Warning {
    const ALL: [(u32, Warning); 8] = [
        (ffi::mjWARN_INERTIA, Warning::Inertia),
        (ffi::mjWARN_CONTACTFULL, Warning::ContactFull),
        (ffi::mjWARN_CNSTRFULL, Warning::ConstraintFull),
        (ffi::mjWARN_VGEOMFULL, Warning::VisualGeomFull),
        (ffi::mjWARN_BADQPOS, Warning::BadQpos),
        (ffi::mjWARN_BADQVEL, Warning::BadQvel),
        (ffi::mjWARN_BADQACC, Warning::BadQacc),
        (ffi::mjWARN_BADCTRL, Warning::BadCtrl),
    ];
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Warning::Inertia => "singular inertia matrix",
            Warning::ContactFull => "contact list full",
            Warning::ConstraintFull => "constraint rows full",
            Warning::VisualGeomFull => "visual geometry list full",
            Warning::BadQpos => "bad number in qpos",
            Warning::BadQvel => "bad number in qvel",
            Warning::BadQacc => "bad number in qacc",
            Warning::BadCtrl => "bad number in ctrl",
        })
    }
}

/// Ids tie a [`Data`] to its [`Model`]; copies get fresh ids.
static NEXT_MODEL_ID: AtomicU64 = AtomicU64::new(1);

/// The XML compiler keeps global state in 2.2.2; loads are serialised.
static LOADER: Mutex<()> = Mutex::new(());

/// MuJoCo's default warning handler prints to stdout and appends to
/// `MUJOCO_LOG.TXT` in the working directory. Warnings reach the caller as
/// [`MujocoError::Unstable`] from the per-data counters instead.
static QUIET_WARNINGS: Once = Once::new();

unsafe extern "C" fn ignore_warning(_message: *const c_char) {}

fn install_quiet_warning_handler() {
    QUIET_WARNINGS.call_once(|| {
        // SAFETY: a plain function-pointer global, written once before any
        // model exists (every simulation starts with a load, which comes
        // through here), so no MuJoCo call can read it concurrently.
        unsafe {
            ffi::mju_user_warning = Some(ignore_warning);
        }
    });
}

/// A compiled MuJoCo model (`mjModel`), owned.
pub struct Model {
    ptr: NonNull<ffi::mjModel>,
    id: u64,
}

// SAFETY: the model is plain memory owned by this value alone; MuJoCo's
// functions read it through `const mjModel*` without hidden shared state.
unsafe impl Send for Model {}
// SAFETY: shared access only reads; the one mutation needs `&mut self`.
unsafe impl Sync for Model {}

/// The model's element counts, each the `mjModel` field of its name as a
/// `usize`.
macro_rules! counts {
    ($($(#[$doc:meta])* $name:ident,)*) => {
        $(
            $(#[$doc])*
            pub fn $name(&self) -> usize {
                count(self.raw().$name)
            }
        )*
    };
}

impl Model {
    /// Loads and compiles an MJCF file; the loader's message on failure.
    pub fn from_xml_file(path: &Path) -> Result<Self, MujocoError> {
        let text = path
            .to_str()
            .ok_or(MujocoError::InvalidInput("path is not UTF-8"))?;
        let c_path =
            CString::new(text).map_err(|_| MujocoError::InvalidInput("path contains NUL"))?;
        // SAFETY: a valid C string and no VFS.
        Self::load(|err, len| unsafe {
            ffi::mj_loadXML(c_path.as_ptr(), std::ptr::null(), err, len)
        })
    }

    /// Compiles MJCF text (through MuJoCo's virtual file system, so files it
    /// refers to by relative path are not found); the loader's message on
    /// failure.
    pub fn from_xml_str(xml: &str) -> Result<Self, MujocoError> {
        let len = c_int::try_from(xml.len())
            .map_err(|_| MujocoError::InvalidInput("XML text too long"))?;
        let vfs = Vfs::new()?;
        // SAFETY: `vfs` is initialised; the name is a C string.
        let status = unsafe { ffi::mj_makeEmptyFileVFS(vfs.ptr.as_ptr(), VFS_NAME.as_ptr(), len) };
        if status != 0 {
            return Err(MujocoError::OutOfMemory);
        }
        // SAFETY: the file was just created as entry 0 with `len` bytes.
        unsafe {
            let data = (*vfs.ptr.as_ptr()).filedata[0].cast::<u8>();
            if data.is_null() {
                return Err(MujocoError::OutOfMemory);
            }
            std::ptr::copy_nonoverlapping(xml.as_ptr(), data, xml.len());
        }
        // SAFETY: the VFS holds the file under that name and outlives the call.
        Self::load(|err, len| unsafe {
            ffi::mj_loadXML(VFS_NAME.as_ptr(), vfs.ptr.as_ptr(), err, len)
        })
    }

    fn load(
        loader: impl FnOnce(*mut c_char, c_int) -> *mut ffi::mjModel,
    ) -> Result<Self, MujocoError> {
        install_quiet_warning_handler();
        let mut error = [0 as c_char; ERROR_BUFFER];
        let raw = {
            // A poisoned lock only means another load panicked; the loader
            // itself holds no Rust state.
            let _guard = LOADER.lock().unwrap_or_else(|e| e.into_inner());
            loader(error.as_mut_ptr(), ERROR_BUFFER as c_int)
        };
        match NonNull::new(raw) {
            Some(ptr) => Ok(Self::own(ptr)),
            None => {
                // SAFETY: MuJoCo writes a NUL-terminated message within the
                // buffer; the last byte stays 0 from the initialisation.
                let text = unsafe { CStr::from_ptr(error.as_ptr()) };
                Err(MujocoError::Load(text.to_string_lossy().trim().to_owned()))
            }
        }
    }

    fn own(ptr: NonNull<ffi::mjModel>) -> Self {
        Self {
            ptr,
            id: NEXT_MODEL_ID.fetch_add(1, Ordering::Relaxed),
        }
    }

    /// An independent copy (its own `eq_active`), for another thread.
    pub fn try_clone(&self) -> Result<Self, MujocoError> {
        // SAFETY: a null destination asks MuJoCo to allocate the copy.
        let raw = unsafe { ffi::mj_copyModel(std::ptr::null_mut(), self.ptr.as_ptr()) };
        NonNull::new(raw)
            .map(Self::own)
            .ok_or(MujocoError::OutOfMemory)
    }

    fn raw(&self) -> &ffi::mjModel {
        // SAFETY: non-null and owned for the lifetime of `self`.
        unsafe { self.ptr.as_ref() }
    }

    counts! {
        /// Number of position coordinates.
        nq,
        /// Number of degrees of freedom.
        nv,
        /// Number of actuators (controls).
        nu,
        /// Number of bodies, the world included.
        nbody,
        /// Number of joints.
        njnt,
        /// Number of sites.
        nsite,
        /// Number of equality constraints.
        neq,
    }

    /// The integration time step in seconds.
    pub fn timestep(&self) -> f64 {
        self.raw().opt.timestep
    }

    /// Whether the model's integrator is semi-implicit Euler.
    pub fn integrator_is_euler(&self) -> bool {
        self.raw().opt.integrator == ffi::mjINT_EULER as c_int
    }

    fn id_of(&self, kind: u32, name: &str) -> Option<usize> {
        let name = CString::new(name).ok()?;
        // SAFETY: valid model and C string; MuJoCo returns −1 when absent.
        let id = unsafe { ffi::mj_name2id(self.ptr.as_ptr(), kind as c_int, name.as_ptr()) };
        usize::try_from(id).ok()
    }

    /// Index of the body called `name`.
    pub fn body(&self, name: &str) -> Option<usize> {
        self.id_of(ffi::mjOBJ_BODY, name)
    }

    /// Index of the joint called `name`.
    pub fn joint(&self, name: &str) -> Option<usize> {
        self.id_of(ffi::mjOBJ_JOINT, name)
    }

    /// Index of the site called `name`.
    pub fn site(&self, name: &str) -> Option<usize> {
        self.id_of(ffi::mjOBJ_SITE, name)
    }

    /// Index of the equality constraint called `name`.
    pub fn equality(&self, name: &str) -> Option<usize> {
        self.id_of(ffi::mjOBJ_EQUALITY, name)
    }

    fn check(kind: &'static str, index: usize, len: usize) -> Result<(), MujocoError> {
        if index < len {
            Ok(())
        } else {
            Err(MujocoError::NoSuchElement { kind, index })
        }
    }

    /// First position coordinate of joint `joint` in `qpos`.
    pub fn joint_qpos_address(&self, joint: usize) -> Result<usize, MujocoError> {
        Self::check("joint", joint, self.njnt())?;
        // SAFETY: `jnt_qposadr` has `njnt` entries; index checked.
        Ok(count(unsafe { *self.raw().jnt_qposadr.add(joint) }))
    }

    /// First degree of freedom of joint `joint` in `qvel`.
    pub fn joint_dof_address(&self, joint: usize) -> Result<usize, MujocoError> {
        Self::check("joint", joint, self.njnt())?;
        // SAFETY: `jnt_dofadr` has `njnt` entries; index checked.
        Ok(count(unsafe { *self.raw().jnt_dofadr.add(joint) }))
    }

    /// Whether equality constraint `eq` is active.
    pub fn eq_active(&self, eq: usize) -> Result<bool, MujocoError> {
        Self::check("equality constraint", eq, self.neq())?;
        // SAFETY: `eq_active` has `neq` entries; index checked.
        Ok(unsafe { *self.raw().eq_active.add(eq) } != 0)
    }

    /// Switches equality constraint `eq` on or off (in the model: 2.2.2).
    pub fn set_eq_active(&mut self, eq: usize, active: bool) -> Result<(), MujocoError> {
        Self::check("equality constraint", eq, self.neq())?;
        // SAFETY: as above, and `&mut self` excludes concurrent readers.
        unsafe { *self.ptr.as_mut().eq_active.add(eq) = u8::from(active) };
        Ok(())
    }
}

impl Drop for Model {
    fn drop(&mut self) {
        // SAFETY: owned and not freed before.
        unsafe { ffi::mj_deleteModel(self.ptr.as_ptr()) }
    }
}

impl fmt::Debug for Model {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Model")
            .field("nq", &self.nq())
            .field("nv", &self.nv())
            .field("nu", &self.nu())
            .field("nbody", &self.nbody())
            .finish()
    }
}

/// MuJoCo's sizes are non-negative `int`s.
fn count(n: c_int) -> usize {
    usize::try_from(n).unwrap_or(0)
}

/// A heap-allocated virtual file system (the struct is 2 MB), emptied and
/// freed on drop.
struct Vfs {
    ptr: NonNull<ffi::mjVFS>,
}

impl Vfs {
    fn new() -> Result<Self, MujocoError> {
        let layout = std::alloc::Layout::new::<ffi::mjVFS>();
        // SAFETY: non-zero size; all-zero bytes are a valid mjVFS (counts,
        // characters and null pointers), and mj_defaultVFS initialises it.
        unsafe {
            let raw = std::alloc::alloc_zeroed(layout).cast::<ffi::mjVFS>();
            let ptr = NonNull::new(raw).ok_or(MujocoError::OutOfMemory)?;
            ffi::mj_defaultVFS(ptr.as_ptr());
            Ok(Self { ptr })
        }
    }
}

impl Drop for Vfs {
    fn drop(&mut self) {
        // SAFETY: frees the files MuJoCo allocated, then our allocation with
        // the layout it was made with.
        unsafe {
            ffi::mj_deleteVFS(self.ptr.as_ptr());
            std::alloc::dealloc(
                self.ptr.as_ptr().cast(),
                std::alloc::Layout::new::<ffi::mjVFS>(),
            );
        }
    }
}

/// The simulation state of one [`Model`] (`mjData`), owned.
pub struct Data {
    ptr: NonNull<ffi::mjData>,
    model_id: u64,
    nq: usize,
    nv: usize,
    nu: usize,
    nbody: usize,
    nsite: usize,
}

// SAFETY: plain memory owned by this value alone.
unsafe impl Send for Data {}

/// Read and write accessors of `mjData` arrays of one number per
/// coordinate, each as long as the model's count `$len`.
macro_rules! arrays {
    ($($(#[$doc:meta])* $get:ident, $get_mut:ident, $len:ident;)*) => {
        $(
            $(#[$doc])*
            pub fn $get(&self) -> &[f64] {
                // SAFETY: the array holds `$len` numbers while the data lives.
                unsafe { std::slice::from_raw_parts(self.raw().$get, self.$len) }
            }

            #[doc = concat!("[`Data::", stringify!($get), "`], writable.")]
            pub fn $get_mut(&mut self) -> &mut [f64] {
                // SAFETY: as above; `&mut self` makes the borrow unique.
                unsafe { std::slice::from_raw_parts_mut(self.raw().$get, self.$len) }
            }
        )*
    };
}

impl Data {
    /// Fresh data for `model`, in its reference configuration.
    pub fn new(model: &Model) -> Result<Self, MujocoError> {
        // SAFETY: a valid model.
        let raw = unsafe { ffi::mj_makeData(model.ptr.as_ptr()) };
        let ptr = NonNull::new(raw).ok_or(MujocoError::OutOfMemory)?;
        Ok(Self {
            ptr,
            model_id: model.id,
            nq: model.nq(),
            nv: model.nv(),
            nu: model.nu(),
            nbody: model.nbody(),
            nsite: model.nsite(),
        })
    }

    fn matches(&self, model: &Model) -> Result<(), MujocoError> {
        if model.id == self.model_id {
            Ok(())
        } else {
            Err(MujocoError::ModelMismatch)
        }
    }

    fn raw(&self) -> &ffi::mjData {
        // SAFETY: non-null and owned for the lifetime of `self`.
        unsafe { self.ptr.as_ref() }
    }

    /// Back to the reference configuration, time 0, warnings cleared (not
    /// `eq_active`, which lives in the model).
    pub fn reset(&mut self, model: &Model) -> Result<(), MujocoError> {
        self.matches(model)?;
        // SAFETY: the data was made for this model.
        unsafe { ffi::mj_resetData(model.ptr.as_ptr(), self.ptr.as_ptr()) };
        Ok(())
    }

    /// Recomputes the derived quantities (positions of bodies and sites, ...)
    /// from the state without advancing time.
    pub fn forward(&mut self, model: &Model) -> Result<(), MujocoError> {
        self.matches(model)?;
        // SAFETY: the data was made for this model.
        unsafe { ffi::mj_forward(model.ptr.as_ptr(), self.ptr.as_ptr()) };
        Ok(())
    }

    /// One integration step; any simulation warning raised during it (or
    /// before, since the last reset) is an error. On bad numbers MuJoCo
    /// resets the state itself, so the error carries the time at which the
    /// failing step began.
    pub fn step(&mut self, model: &Model) -> Result<(), MujocoError> {
        self.matches(model)?;
        let time = self.time();
        // SAFETY: the data was made for this model.
        unsafe { ffi::mj_step(model.ptr.as_ptr(), self.ptr.as_ptr()) };
        match self.warning() {
            Some(warning) => Err(MujocoError::Unstable { warning, time }),
            None => Ok(()),
        }
    }

    /// The first warning MuJoCo has counted since the last reset.
    pub fn warning(&self) -> Option<Warning> {
        let stats = &self.raw().warning;
        Warning::ALL.iter().find_map(|&(index, warning)| {
            stats
                .get(index as usize)
                .filter(|s| s.number > 0)
                .map(|_| warning)
        })
    }

    /// Simulated time in seconds.
    pub fn time(&self) -> f64 {
        self.raw().time
    }

    arrays! {
        /// Position coordinates (`nq`); call [`Data::forward`] after
        /// writing them.
        qpos, qpos_mut, nq;
        /// Velocities (`nv`).
        qvel, qvel_mut, nv;
        /// Controls (`nu`).
        ctrl, ctrl_mut, nu;
    }

    /// Actuator forces (`nu`) of the last step.
    pub fn actuator_force(&self) -> &[f64] {
        // SAFETY: `actuator_force` holds `nu` numbers.
        unsafe { std::slice::from_raw_parts(self.raw().actuator_force, self.nu) }
    }

    /// # Safety
    /// `ptr` points at an array of at least `3 (index + 1)` numbers.
    unsafe fn triple(ptr: *const f64, index: usize) -> [f64; 3] {
        // SAFETY: guaranteed by the caller.
        unsafe {
            [
                *ptr.add(3 * index),
                *ptr.add(3 * index + 1),
                *ptr.add(3 * index + 2),
            ]
        }
    }

    /// World position of body `body`'s frame (valid after a step or
    /// [`Data::forward`]).
    pub fn xpos(&self, body: usize) -> Result<[f64; 3], MujocoError> {
        Model::check("body", body, self.nbody)?;
        // SAFETY: `xpos` holds 3 numbers per body; index checked.
        Ok(unsafe { Self::triple(self.raw().xpos, body) })
    }

    /// World orientation of body `body` as a unit quaternion (w, x, y, z).
    pub fn xquat(&self, body: usize) -> Result<[f64; 4], MujocoError> {
        Model::check("body", body, self.nbody)?;
        let q = self.raw().xquat;
        // SAFETY: `xquat` holds 4 numbers per body; index checked.
        Ok(unsafe {
            [
                *q.add(4 * body),
                *q.add(4 * body + 1),
                *q.add(4 * body + 2),
                *q.add(4 * body + 3),
            ]
        })
    }

    /// World position of site `site`.
    pub fn site_xpos(&self, site: usize) -> Result<[f64; 3], MujocoError> {
        Model::check("site", site, self.nsite)?;
        // SAFETY: `site_xpos` holds 3 numbers per site; index checked.
        Ok(unsafe { Self::triple(self.raw().site_xpos, site) })
    }
}

impl Drop for Data {
    fn drop(&mut self) {
        // SAFETY: owned and not freed before.
        unsafe { ffi::mj_deleteData(self.ptr.as_ptr()) }
    }
}

impl fmt::Debug for Data {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Data").field("time", &self.time()).finish()
    }
}
