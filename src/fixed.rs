//! Reserved room that cannot reallocate by accident.
//!
//! A [`FixedVec`] allocates its capacity once, when it is made. After
//! that, no more memory is allocated: a push past the capacity returns
//! [`Full`] and changes nothing, where a `Vec` would reallocate. The
//! topology change of the real-time loop (the cutter's element arrays and
//! vertex lists, the model's batches, incidences and new vertices) takes
//! its room from these, so running out is a value to report, never an
//! allocation in the tick.
//!
//! A [`FixedDeque`] is the same for a first-in first-out queue.
//!
//! A clone reserves the same capacity as the original (a cloned `Vec`
//! keeps only its length).

use std::collections::VecDeque;
use std::fmt;
use std::ops::{Deref, DerefMut, Range};

/// A [`FixedVec`] has no room for what was asked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Full;

impl fmt::Display for Full {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("reserved room is full")
    }
}

impl std::error::Error for Full {}

/// A vector of at most [`FixedVec::capacity`] items, all reserved when it
/// is made. Reads go through the slice it derefs to.
#[derive(Debug, PartialEq)]
pub struct FixedVec<T> {
    items: Vec<T>,
    cap: usize,
}

impl<T> Default for FixedVec<T> {
    /// Empty, with no room.
    fn default() -> Self {
        Self::with_capacity(0)
    }
}

impl<T> FixedVec<T> {
    /// Empty, with room for `cap` items (allocated now).
    pub fn with_capacity(cap: usize) -> Self {
        Self {
            items: Vec::with_capacity(cap),
            cap,
        }
    }

    /// `items`, with room for `cap` in all (allocated now).
    ///
    /// # Panics
    /// When `items` holds more than `cap`.
    pub fn from_vec(mut items: Vec<T>, cap: usize) -> Self {
        assert!(items.len() <= cap, "{} items, room for {cap}", items.len());
        items.reserve_exact(cap - items.len());
        Self { items, cap }
    }

    /// Items it can hold.
    pub fn capacity(&self) -> usize {
        self.cap
    }

    /// Items it can still take.
    pub fn room(&self) -> usize {
        self.cap - self.items.len()
    }

    /// Appends `x`, or returns `Full` (and drops `x`) when there is no room.
    pub fn try_push(&mut self, x: T) -> Result<(), Full> {
        if self.items.len() == self.cap {
            return Err(Full);
        }
        self.items.push(x);
        Ok(())
    }

    /// Removes the last item.
    pub fn pop(&mut self) -> Option<T> {
        self.items.pop()
    }

    /// Keeps the first `len` items (all when there are fewer).
    pub fn truncate(&mut self, len: usize) {
        self.items.truncate(len);
    }

    /// Removes every item; the room stays.
    pub fn clear(&mut self) {
        self.items.clear();
    }

    pub fn as_slice(&self) -> &[T] {
        &self.items
    }

    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.items
    }
}

impl<T: Clone> FixedVec<T> {
    /// Appends a copy of the items in `range`, or changes nothing and
    /// returns `Full` when they do not fit.
    ///
    /// # Panics
    /// When `range` is not within the items.
    pub fn try_extend_from_within(&mut self, range: Range<usize>) -> Result<(), Full> {
        if range.len() > self.room() {
            return Err(Full);
        }
        self.items.extend_from_within(range);
        Ok(())
    }

    /// Grows to `len` items with copies of `value` (shrinks when `len` is
    /// smaller), or changes nothing and returns `Full` when `len` is over
    /// the capacity.
    pub fn try_resize(&mut self, len: usize, value: T) -> Result<(), Full> {
        if len > self.cap {
            return Err(Full);
        }
        self.items.resize(len, value);
        Ok(())
    }
}

impl<T: Clone> Clone for FixedVec<T> {
    fn clone(&self) -> Self {
        let mut items = Vec::with_capacity(self.cap);
        items.extend_from_slice(&self.items);
        Self {
            items,
            cap: self.cap,
        }
    }
}

impl<T> Deref for FixedVec<T> {
    type Target = [T];

    fn deref(&self) -> &[T] {
        &self.items
    }
}

impl<T> DerefMut for FixedVec<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.items
    }
}

impl<'a, T> IntoIterator for &'a FixedVec<T> {
    type Item = &'a T;
    type IntoIter = std::slice::Iter<'a, T>;

    fn into_iter(self) -> Self::IntoIter {
        self.items.iter()
    }
}

/// A first-in first-out queue of at most [`FixedDeque::capacity`] items,
/// all reserved when it is made.
#[derive(Debug)]
pub struct FixedDeque<T> {
    items: VecDeque<T>,
    cap: usize,
}

impl<T> Default for FixedDeque<T> {
    /// Empty, with no room.
    fn default() -> Self {
        Self::with_capacity(0)
    }
}

impl<T> FixedDeque<T> {
    /// Empty, with room for `cap` items (allocated now).
    pub fn with_capacity(cap: usize) -> Self {
        Self {
            items: VecDeque::with_capacity(cap),
            cap,
        }
    }

    /// Items it can hold.
    pub fn capacity(&self) -> usize {
        self.cap
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Appends `x` at the back, or returns `Full` (and drops `x`) when
    /// there is no room.
    pub fn try_push_back(&mut self, x: T) -> Result<(), Full> {
        if self.items.len() == self.cap {
            return Err(Full);
        }
        self.items.push_back(x);
        Ok(())
    }

    /// Removes the oldest item.
    pub fn pop_front(&mut self) -> Option<T> {
        self.items.pop_front()
    }

    /// Removes every item; the room stays.
    pub fn clear(&mut self) {
        self.items.clear();
    }

    /// The items, oldest first.
    pub fn iter(&self) -> std::collections::vec_deque::Iter<'_, T> {
        self.items.iter()
    }
}

impl<T: Clone> Clone for FixedDeque<T> {
    fn clone(&self) -> Self {
        let mut items = VecDeque::with_capacity(self.cap);
        items.extend(self.items.iter().cloned());
        Self {
            items,
            cap: self.cap,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_deque_refuses_past_its_room_and_keeps_its_order() {
        let mut q = FixedDeque::with_capacity(2);
        q.try_push_back(1).unwrap();
        q.try_push_back(2).unwrap();
        assert_eq!(q.try_push_back(3), Err(Full));
        assert_eq!(q.pop_front(), Some(1));
        q.try_push_back(4).unwrap();
        assert_eq!(q.iter().copied().collect::<Vec<_>>(), [2, 4]);
        let mut c = q.clone();
        assert_eq!((c.len(), c.capacity()), (2, 2));
        assert_eq!(c.try_push_back(5), Err(Full));
        c.clear();
        assert!(c.is_empty() && !q.is_empty());
    }

    #[test]
    fn a_push_past_the_capacity_is_refused_and_changes_nothing() {
        let mut v = FixedVec::with_capacity(2);
        assert_eq!(v.try_push(1), Ok(()));
        assert_eq!(v.try_push(2), Ok(()));
        assert_eq!(v.try_push(3), Err(Full));
        assert_eq!(v.as_slice(), &[1, 2]);
        assert_eq!((v.len(), v.capacity(), v.room()), (2, 2, 0));
    }

    #[test]
    fn emptied_room_can_be_used_again() {
        let mut v = FixedVec::with_capacity(3);
        for x in 0..3 {
            v.try_push(x).unwrap();
        }
        assert_eq!(v.pop(), Some(2));
        v.try_push(7).unwrap();
        v.truncate(1);
        assert_eq!(v.as_slice(), &[0]);
        v.clear();
        assert!(v.is_empty());
        assert_eq!(v.room(), 3);
    }

    #[test]
    fn extending_and_resizing_fit_the_room_or_change_nothing() {
        let mut v = FixedVec::from_vec(vec![1, 2, 3], 8);
        assert_eq!(v.capacity(), 8);
        v.try_extend_from_within(0..2).unwrap();
        assert_eq!(v.as_slice(), &[1, 2, 3, 1, 2]);
        assert_eq!(v.try_extend_from_within(0..5), Err(Full));
        assert_eq!(v.len(), 5);
        assert_eq!(v.try_resize(9, 0), Err(Full));
        v.try_resize(8, 0).unwrap();
        assert_eq!(v.as_slice(), &[1, 2, 3, 1, 2, 0, 0, 0]);
        assert_eq!(v.try_push(4), Err(Full));
        v.try_resize(2, 0).unwrap();
        assert_eq!(v.as_slice(), &[1, 2]);
    }

    #[test]
    fn a_clone_keeps_the_room() {
        let mut v = FixedVec::with_capacity(100);
        v.try_push(1u32).unwrap();
        let mut w = v.clone();
        assert_eq!(w.capacity(), 100);
        for x in 0..99 {
            w.try_push(x).unwrap();
        }
        assert_eq!(w.try_push(0), Err(Full));
    }

    #[test]
    fn writes_go_through_the_slice() {
        let mut v = FixedVec::from_vec(vec![3, 1, 2], 3);
        v[0] = 5;
        v.sort_unstable();
        assert_eq!(&*v, &[1, 2, 5]);
    }

    #[test]
    #[should_panic(expected = "room for 1")]
    fn more_items_than_room_is_a_mistake_at_start_up() {
        let _ = FixedVec::from_vec(vec![1, 2], 1);
    }
}
