# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""A chunk's record batch over its 2-D blocks without a Python object per column (issue 12):
:func:`batch_from_blocks`, used by :meth:`octopod.results.TableWriter._from_blocks`.

The batch is handed to pyarrow through the Arrow C data interface (the stable ABI Arrow
defines for zero-copy exchange, https://arrow.apache.org/docs/format/CDataInterface.html): a
struct array whose children are the rows of the blocks, each a primitive array of two buffers
(no validity bitmap: every value is present, the fields are required) pointing into its block's
memory.  ``pyarrow.RecordBatch._import_from_c`` builds the batch in C++; the blocks are kept
alive until Arrow releases the batch's last buffer (the release callback drops them, with the
GIL).  No copy, nothing computed: the same arrays as one ``pa.Array`` slice per column (the
reference: ``results._arrays_by_column``; ``tests/test_transfer.py``)."""

from cpython.ref cimport Py_DECREF, Py_INCREF, PyObject
from libc.stdint cimport int64_t, uintptr_t
from libc.stdlib cimport free, malloc

import pyarrow as pa


cdef struct ArrowArray:
    int64_t length
    int64_t null_count
    int64_t offset
    int64_t n_buffers
    int64_t n_children
    const void** buffers
    ArrowArray** children
    ArrowArray* dictionary
    void (*release)(ArrowArray*) noexcept nogil
    void* private_data


cdef struct Holder:
    # one allocation: the parent's buffer pointer, its children and their buffer pointers, and
    # the Python object that owns the memory they point into (the parent struct itself is the
    # caller's, moved by the import: Arrow frees this through its private_data)
    const void* parent_buffers[1]
    ArrowArray* kids
    ArrowArray** kid_ptrs
    const void** kid_buffers
    PyObject* keep


cdef void _release_child(ArrowArray* a) noexcept nogil:
    a.release = NULL


cdef void _release(ArrowArray* a) noexcept nogil:
    # ``a`` may be the consumer's moved copy of the parent: everything is found through
    # private_data, the Holder
    cdef Holder* h = <Holder*>a.private_data
    cdef PyObject* keep = h.keep
    a.release = NULL
    free(h)
    with gil:
        Py_DECREF(<object>keep)


def batch_from_blocks(addresses, row_bytes, rows, const Py_ssize_t[::1] block_of,
                      const Py_ssize_t[::1] row_of, int64_t n, keep, schema):
    """The record batch of ``schema`` (K fields of fixed-width types) whose column c is row
    row_of[c] of block block_of[c]: the block's data at addresses[b], row_bytes[b] bytes per
    row, rows[b] rows (C-contiguous, of the field's type; the caller checks), n values per
    row.  ``keep``: what owns that memory (held until Arrow releases the batch)."""
    cdef Py_ssize_t K = block_of.shape[0], B = len(addresses), c, b
    if row_of.shape[0] != K or len(row_bytes) != B or len(rows) != B or n < 0:
        raise ValueError("batch_from_blocks: shapes")
    cdef uintptr_t[64] base
    cdef Py_ssize_t[64] stride
    cdef Py_ssize_t[64] count
    if B > 64:
        raise ValueError("batch_from_blocks: at most 64 blocks")
    for b in range(B):
        base[b] = <uintptr_t>addresses[b]
        stride[b] = row_bytes[b]
        count[b] = rows[b]
    for c in range(K):
        if not (0 <= block_of[c] < B and 0 <= row_of[c] < count[block_of[c]]):
            raise ValueError("batch_from_blocks: a column outside the blocks")
    cdef size_t size = sizeof(Holder) + K * (sizeof(ArrowArray) + sizeof(ArrowArray*)
                                             + 2 * sizeof(void*))
    cdef Holder* h = <Holder*>malloc(size)
    if h == NULL:
        raise MemoryError()
    cdef char* p = <char*>h + sizeof(Holder)
    h.kids = <ArrowArray*>p
    h.kid_ptrs = <ArrowArray**>(p + K * sizeof(ArrowArray))
    h.kid_buffers = <const void**>(p + K * (sizeof(ArrowArray) + sizeof(ArrowArray*)))
    cdef ArrowArray* kid
    cdef ArrowArray parent
    with nogil:
        for c in range(K):
            kid = &h.kids[c]
            h.kid_buffers[2 * c] = NULL
            h.kid_buffers[2 * c + 1] = <const void*>(base[block_of[c]]
                                                    + row_of[c] * stride[block_of[c]])
            kid.length = n
            kid.null_count = 0
            kid.offset = 0
            kid.n_buffers = 2
            kid.n_children = 0
            kid.buffers = &h.kid_buffers[2 * c]
            kid.children = NULL
            kid.dictionary = NULL
            kid.release = _release_child
            kid.private_data = NULL
            h.kid_ptrs[c] = kid
    h.parent_buffers[0] = NULL
    parent.length = n
    parent.null_count = 0
    parent.offset = 0
    parent.n_buffers = 1
    parent.n_children = K
    parent.buffers = h.parent_buffers
    parent.children = h.kid_ptrs
    parent.dictionary = NULL
    parent.release = _release
    parent.private_data = h
    Py_INCREF(keep)
    h.keep = <PyObject*>keep
    try:
        return pa.RecordBatch._import_from_c(<uintptr_t>&parent, schema)
    finally:
        # not moved by the import (it failed before): released here. (A failed import may
        # also have moved and released it, freeing h: only the struct on this stack is read,
        # a review of the ninth session)
        if parent.release != NULL:
            parent.release(&parent)
