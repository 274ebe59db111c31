"""The curated public API: every name in __all__ resolves."""

import fixverify


def test_all_names_resolve():
    for name in fixverify.__all__:
        assert getattr(fixverify, name) is not None, name
    assert len(set(fixverify.__all__)) == len(fixverify.__all__)
