//! One plan per buffer. Each object that lives in a caller's `f64` buffer
//! describes its regions once, as a [`Plan`]: a function that takes them in
//! order from an [`Arena`]. Run on a [`Size`] the plan adds up the buffer's
//! length; run on a [`Carve`] it cuts the same regions off the buffer. So
//! the length an object asks for and the layout it uses cannot disagree,
//! and a buffer that is too short is an error before anything is written.
//!
//! Regions are typed: `f64` slices, [`Indices`] (positions stored exactly
//! as `f64`, below 2⁵³) and [`Flags`], so that an index region is never
//! read as a number or a number as an index.

use crate::Error;

/// Where a plan takes its regions from: a length count or a buffer.
pub(crate) trait Arena {
    /// A region of `f64`s: nothing when sizing, a slice when carving.
    type Region;
    /// A region of indices.
    type Indices;
    /// A region of flags.
    type Flags;

    /// The next `len` entries.
    fn take(&mut self, len: usize) -> Result<Self::Region, Error>;
    /// The next `len` entries, holding indices.
    fn take_indices(&mut self, len: usize) -> Result<Self::Indices, Error>;
    /// The next `len` entries, holding flags.
    fn take_flags(&mut self, len: usize) -> Result<Self::Flags, Error>;

    /// The next `rows × cols` entries (a row-major matrix).
    fn take_matrix(&mut self, rows: usize, cols: usize) -> Result<Self::Region, Error> {
        self.take(rows.saturating_mul(cols))
    }
}

/// A buffer layout: its regions in the order they are taken.
pub(crate) trait Plan {
    /// The regions, as `Parts<Region, Indices, Flags>` of the arena.
    type Parts<R, I, F>;

    /// Takes the regions from `arena` in order.
    fn lay_out<A: Arena>(&self, arena: &mut A) -> Result<PartsIn<Self, A>, Error>;

    /// The buffer length the plan needs (saturating at `usize::MAX`, which
    /// no buffer reaches).
    fn required_len(&self) -> usize {
        let mut size = Size::default();
        match self.lay_out(&mut size) {
            Ok(_) => size.total,
            Err(_) => usize::MAX,
        }
    }

    /// Cuts the plan's regions off the front of `buf`; the rest of `buf`
    /// is left alone. Err(BufferTooSmall) with the plan's whole length if
    /// `buf` is shorter, before any region is handed out.
    fn carve<'a>(&self, buf: &'a mut [f64]) -> Result<Carved<'a, Self>, Error> {
        let required = self.required_len();
        let provided = buf.len();
        if provided < required {
            return Err(Error::BufferTooSmall { required, provided });
        }
        self.lay_out(&mut Carve {
            rest: buf,
            required,
        })
    }

    /// The plan's `f64` regions read from the front of `buf`, for readers
    /// that share it (threads, or `&self` methods). Err(BufferTooSmall) as
    /// [`Plan::carve`]; nothing is written, so the length is summed only
    /// for the error (views are taken on every prediction).
    fn view<'a>(&self, buf: &'a [f64]) -> Result<Viewed<'a, Self>, Error> {
        self.lay_out(&mut View { rest: buf })
            .map_err(|_| Error::BufferTooSmall {
                required: self.required_len(),
                provided: buf.len(),
            })
    }
}

/// Declares a plan's regions once: the struct that holds them and the
/// [`Plan`] that takes them, from one list of `field: Type = take` lines
/// in buffer order (the struct's fields are declared in the same order).
/// `let`s before the list name what the takes share. The plan is a type
/// declared elsewhere (`= Plan`), or, when it holds nothing but its sizes,
/// declared first in the same invocation.
///
/// ```text
/// regions! {
///     /// The sizes: n representers, ny outcomes.
///     struct EvalPlan { n: usize, ny: usize }
///     /// a = L⁻¹k and the counts of the argmax.
///     struct EvalWork<R> |plan, a| {
///         a: R = a.take(plan.n)?,
///         counts: R = a.take_matrix(plan.ny, plan.n)?,
///     }
/// }
/// ```
macro_rules! regions {
    (
        $(#[$plan_attr:meta])*
        $plan_vis:vis struct $plan:ident { $($plan_field:ident: $plan_ty:ty),+ $(,)? }
        $(#[$attr:meta])*
        $vis:vis struct $parts:ident<$($generic:ident),+> |$p:ident, $a:ident|
        $($rest:tt)*
    ) => {
        $(#[$plan_attr])*
        $plan_vis struct $plan { $($plan_field: $plan_ty),+ }

        $crate::plan::regions! {
            $(#[$attr])*
            $vis struct $parts<$($generic),+> = $plan |$p, $a| $($rest)*
        }
    };
    (
        $(#[$attr:meta])*
        $vis:vis struct $parts:ident<$($generic:ident),+> = $plan:ident |$p:ident, $a:ident|
        $(let $name:pat = $value:expr;)*
        {
            $($(#[$field_attr:meta])* $field_vis:vis $field:ident: $ty:ty = $take:expr),+ $(,)?
        }
    ) => {
        $(#[$attr])*
        $vis struct $parts<$($generic),+> {
            $($(#[$field_attr])* $field_vis $field: $ty,)+
        }

        impl $crate::plan::Plan for $plan {
            type Parts<R, I, F> = $parts<$($generic),+>;

            fn lay_out<A: $crate::plan::Arena>(
                &self,
                $a: &mut A,
            ) -> Result<$crate::plan::PartsIn<Self, A>, $crate::Error> {
                let $p = self;
                $(let $name = $value;)*
                Ok($parts { $($field: $take,)+ })
            }
        }
    };
}
pub(crate) use regions;

/// A plan's regions read from a buffer; index and flag regions are
/// skipped.
pub(crate) type Viewed<'a, P> = <P as Plan>::Parts<&'a [f64], (), ()>;

/// A plan's regions as arena `A` hands them out.
pub(crate) type PartsIn<P, A> =
    <P as Plan>::Parts<<A as Arena>::Region, <A as Arena>::Indices, <A as Arena>::Flags>;

/// A plan's regions cut from a buffer.
pub(crate) type Carved<'a, P> = <P as Plan>::Parts<&'a mut [f64], Indices<'a>, Flags<'a>>;

/// The arena that counts: every region is a length added to the total.
#[derive(Default)]
pub(crate) struct Size {
    total: usize,
}

impl Size {
    fn add(&mut self, len: usize) {
        self.total = self.total.saturating_add(len);
    }
}

impl Arena for Size {
    type Region = ();
    type Indices = ();
    type Flags = ();

    fn take(&mut self, len: usize) -> Result<(), Error> {
        self.add(len);
        Ok(())
    }

    fn take_indices(&mut self, len: usize) -> Result<(), Error> {
        self.add(len);
        Ok(())
    }

    fn take_flags(&mut self, len: usize) -> Result<(), Error> {
        self.add(len);
        Ok(())
    }
}

/// The arena that cuts: every region is the next slice of the buffer.
struct Carve<'a> {
    rest: &'a mut [f64],
    /// The plan's whole length, for the error.
    required: usize,
}

impl<'a> Arena for Carve<'a> {
    type Region = &'a mut [f64];
    type Indices = Indices<'a>;
    type Flags = Flags<'a>;

    fn take(&mut self, len: usize) -> Result<&'a mut [f64], Error> {
        let rest = core::mem::take(&mut self.rest);
        let provided = rest.len();
        let (region, rest) = rest
            .split_at_mut_checked(len)
            .ok_or(Error::BufferTooSmall {
                required: self.required,
                provided,
            })?;
        self.rest = rest;
        Ok(region)
    }

    fn take_indices(&mut self, len: usize) -> Result<Indices<'a>, Error> {
        self.take(len).map(Indices)
    }

    fn take_flags(&mut self, len: usize) -> Result<Flags<'a>, Error> {
        self.take(len).map(Flags)
    }
}

/// The arena that reads: every region is the next slice of a shared
/// buffer.
struct View<'a> {
    rest: &'a [f64],
}

impl<'a> View<'a> {
    /// The next `len` entries; the error's lengths are the plan's, filled
    /// in by [`Plan::view`].
    fn next(&mut self, len: usize) -> Result<&'a [f64], Error> {
        let (region, rest) = self
            .rest
            .split_at_checked(len)
            .ok_or(Error::BufferTooSmall {
                required: len,
                provided: self.rest.len(),
            })?;
        self.rest = rest;
        Ok(region)
    }
}

impl<'a> Arena for View<'a> {
    type Region = &'a [f64];
    type Indices = ();
    type Flags = ();

    #[inline]
    fn take(&mut self, len: usize) -> Result<&'a [f64], Error> {
        self.next(len)
    }

    fn take_indices(&mut self, len: usize) -> Result<(), Error> {
        self.next(len).map(|_| ())
    }

    fn take_flags(&mut self, len: usize) -> Result<(), Error> {
        self.next(len).map(|_| ())
    }
}

/// What an empty index slot holds: no index is negative.
const NO_INDEX: f64 = -1.0;

/// A region of indices (or empty slots), each stored exactly as an `f64`.
pub(crate) struct Indices<'a>(&'a mut [f64]);

impl Indices<'_> {
    /// The number of slots.
    pub(crate) fn len(&self) -> usize {
        self.0.len()
    }

    /// The index in slot `i`; `None` for an empty slot or past the end.
    #[inline]
    pub(crate) fn get(&self, i: usize) -> Option<usize> {
        match self.0.get(i) {
            // Stored by `set` from a usize below 2⁵³, so the cast is exact.
            Some(&v) if v >= 0.0 => Some(v as usize),
            _ => None,
        }
    }

    /// Stores `index` (or an empty slot) in slot `i`; nothing past the end.
    #[inline]
    pub(crate) fn set(&mut self, i: usize, index: Option<usize>) {
        if let Some(slot) = self.0.get_mut(i) {
            *slot = index.map_or(NO_INDEX, |v| v as f64);
        }
    }

    /// Empties every slot.
    pub(crate) fn clear(&mut self) {
        self.0.fill(NO_INDEX);
    }
}

/// A region of flags, each stored as 0.0 or 1.0.
pub(crate) struct Flags<'a>(&'a mut [f64]);

impl Flags<'_> {
    /// The flag in slot `i`; false past the end.
    #[inline]
    pub(crate) fn get(&self, i: usize) -> bool {
        self.0.get(i).is_some_and(|&v| v != 0.0)
    }

    /// Sets slot `i`; nothing past the end.
    #[inline]
    pub(crate) fn set(&mut self, i: usize, flag: bool) {
        if let Some(slot) = self.0.get_mut(i) {
            *slot = if flag { 1.0 } else { 0.0 };
        }
    }

    /// Clears every flag.
    pub(crate) fn clear(&mut self) {
        self.0.fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three regions of lengths given at run time.
    struct Three {
        a: usize,
        rows: usize,
        cols: usize,
    }

    impl Three {
        /// `a` entries, a `rows × cols` matrix, two indices and three flags.
        fn new(a: usize, rows: usize, cols: usize) -> Self {
            Three { a, rows, cols }
        }
    }

    regions! {
        struct Parts<R, I, F> = Three |plan, arena| {
            a: R = arena.take(plan.a)?,
            m: R = arena.take_matrix(plan.rows, plan.cols)?,
            idx: I = arena.take_indices(2)?,
            flags: F = arena.take_flags(3)?,
        }
    }

    #[test]
    fn the_size_is_the_sum_of_the_regions_and_carving_cuts_them_in_order() {
        let plan = Three::new(2, 2, 3);
        assert_eq!(plan.required_len(), 2 + 6 + 2 + 3);
        let mut buf = [0.0; 16];
        let parts = plan.carve(&mut buf).unwrap();
        assert_eq!((parts.a.len(), parts.m.len()), (2, 6));
        parts.a[1] = 1.0;
        parts.m[5] = 2.0;
        let (mut idx, mut flags) = (parts.idx, parts.flags);
        idx.set(0, Some(7));
        idx.set(1, None);
        flags.set(2, true);
        assert_eq!(
            buf,
            [
                0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 7.0, -1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0
            ]
        );
    }

    #[test]
    fn a_short_buffer_is_refused_with_the_whole_length_before_any_region() {
        let plan = Three::new(2, 2, 3);
        let mut buf = [5.0; 12];
        assert_eq!(
            plan.carve(&mut buf).err(),
            Some(Error::BufferTooSmall {
                required: 13,
                provided: 12
            })
        );
        assert_eq!(buf, [5.0; 12]);
    }

    #[test]
    fn a_view_reads_the_regions_a_carve_wrote_and_refuses_a_short_buffer() {
        let plan = Three::new(2, 1, 3);
        let mut buf = [0.0; 10];
        let parts = plan.carve(&mut buf).unwrap();
        parts.m.copy_from_slice(&[1.0, 2.0, 3.0]);
        let read = plan.view(&buf).unwrap();
        assert_eq!((read.a, read.m), (&[0.0, 0.0][..], &[1.0, 2.0, 3.0][..]));
        assert_eq!(
            plan.view(&buf[..9]).err(),
            Some(Error::BufferTooSmall {
                required: 10,
                provided: 9
            })
        );
    }

    #[test]
    fn a_size_that_overflows_saturates_and_no_buffer_satisfies_it() {
        let plan = Three::new(1, usize::MAX, 2);
        assert_eq!(plan.required_len(), usize::MAX);
        assert!(plan.carve(&mut [0.0; 4]).is_err());
    }

    #[test]
    fn indices_and_flags_read_back_what_was_stored_and_nothing_past_the_end() {
        let mut buf = [0.0; 3];
        let mut idx = Indices(&mut buf);
        idx.clear();
        assert_eq!((idx.get(0), idx.len()), (None, 3));
        idx.set(2, Some((1 << 53) - 1));
        idx.set(3, Some(1));
        assert_eq!((idx.get(2), idx.get(3)), (Some((1 << 53) - 1), None));
        let mut buf = [0.0; 2];
        let mut flags = Flags(&mut buf);
        flags.set(0, true);
        flags.set(9, true);
        assert!(flags.get(0) && !flags.get(1) && !flags.get(9));
        flags.clear();
        assert!(!flags.get(0));
    }
}
