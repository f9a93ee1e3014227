//! A fixed-capacity ring buffer (PX4 EKF2 `RingBuffer.h`): the delayed-horizon queues of IMU
//! deltas, observations and output states, without allocation.

use serde::{Deserialize, Serialize};

/// A queue of at most `N` values; pushing onto a full one drops the oldest (counted).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(bound(serialize = "T: Serialize", deserialize = "T: Deserialize<'de> + Copy"))]
pub struct Ring<T, const N: usize> {
    #[serde(with = "crate::serde_array")]
    items: [T; N],
    /// Index of the oldest.
    head: u8,
    len: u8,
    /// Values dropped because the queue was full.
    pub dropped: u32,
}

impl<T: Copy + Default, const N: usize> Default for Ring<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Copy + Default, const N: usize> Ring<T, N> {
    /// An empty queue.
    pub fn new() -> Self {
        assert!(N > 0 && N < 256, "ring capacity 1..=255");
        Self {
            items: [T::default(); N],
            head: 0,
            len: 0,
            dropped: 0,
        }
    }

    /// Number of values queued (a restored ring is trusted no further than its capacity).
    pub fn len(&self) -> usize {
        usize::from(self.len).min(N)
    }

    fn head(&self) -> usize {
        usize::from(self.head) % N
    }

    /// `true` if nothing is queued.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends `value` (the newest), dropping the oldest if full.
    pub fn push(&mut self, value: T) {
        if self.len() == N {
            self.pop_oldest();
            self.dropped += 1;
        }
        let tail = (self.head() + self.len()) % N;
        self.items[tail] = value;
        self.len = self.len() as u8 + 1;
    }

    /// The oldest value, if any.
    pub fn oldest(&self) -> Option<&T> {
        (!self.is_empty()).then(|| &self.items[self.head()])
    }

    /// The newest value, if any.
    pub fn newest(&self) -> Option<&T> {
        (!self.is_empty()).then(|| &self.items[(self.head() + self.len() - 1) % N])
    }

    /// Removes and returns the oldest value.
    pub fn pop_oldest(&mut self) -> Option<T> {
        let value = *self.oldest()?;
        self.head = ((self.head() + 1) % N) as u8;
        self.len = self.len() as u8 - 1;
        Some(value)
    }

    /// Removes and returns the oldest value if `ready` says so.
    pub fn pop_if(&mut self, ready: impl Fn(&T) -> bool) -> Option<T> {
        if ready(self.oldest()?) {
            self.pop_oldest()
        } else {
            None
        }
    }

    /// The values, oldest first, mutable.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = &mut T> + '_ {
        let (head, len) = (self.head(), self.len());
        let (a, b) = self.items.split_at_mut(head);
        b.iter_mut().chain(a.iter_mut()).take(len)
    }

    /// The values, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &T> + '_ {
        let (head, len) = (self.head(), self.len());
        self.items[head..]
            .iter()
            .chain(self.items[..head].iter())
            .take(len)
    }

    /// Empties the queue.
    pub fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_ring_drops_its_oldest_and_keeps_the_order() {
        let mut r: Ring<u32, 3> = Ring::new();
        assert!(r.is_empty() && r.oldest().is_none());
        for i in 1..=5 {
            r.push(i);
        }
        assert_eq!(r.iter().copied().collect::<Vec<_>>(), [3, 4, 5]);
        assert_eq!((r.dropped, r.newest(), r.len()), (2, Some(&5), 3));
        assert_eq!(r.pop_if(|v| *v > 3), None);
        assert_eq!(r.pop_oldest(), Some(3));
        r.iter_mut().for_each(|v| *v *= 10);
        assert_eq!(r.iter().copied().collect::<Vec<_>>(), [40, 50]);
        r.push(6);
        r.push(7);
        assert_eq!(r.iter().copied().collect::<Vec<_>>(), [50, 6, 7]);
        r.clear();
        assert_eq!(r.len(), 0);
    }
}
