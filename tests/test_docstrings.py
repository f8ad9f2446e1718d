"""Every public name documents itself with an example (the examples run as doctests)."""

import inspect

import pytest

import smartbeam


@pytest.mark.parametrize("name", [n for n in smartbeam.__all__
                                  if inspect.isclass(getattr(smartbeam, n))
                                  or inspect.isfunction(getattr(smartbeam, n))])
def test_public_api_has_numpydoc_examples(name):
    doc = inspect.getdoc(getattr(smartbeam, name)) or ""
    assert "Examples\n--------" in doc, f"{name} has no Examples section"
    assert ">>>" in doc
