"""The operator token file: generated once, readable by its owner only."""

import stat

from rowpilot.api.auth import load_or_create_token, token_matches


def test_token_is_generated_once_into_a_private_file(tmp_path):
    path = tmp_path / "dir" / "token"
    token = load_or_create_token(path)
    assert len(token) >= 24
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert load_or_create_token(path) == token  # the same on the next start


def test_bearer_header_check():
    assert token_matches("Bearer abc", "abc")
    assert not token_matches("Bearer abd", "abc")
    assert not token_matches("abc", "abc")
    assert not token_matches(None, "abc")
