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


def test_the_scheme_is_case_insensitive_and_odd_headers_do_not_raise():
    for header in ("bearer abc", "BEARER abc", "Bearer   abc", " Bearer abc "):
        assert token_matches(header, "abc"), header
    for header in ("Bearerabc", "Basic abc", "Bearer", "", "Bearer é", "Bearer abc def"):
        assert not token_matches(header, "abc"), header


def test_a_token_file_others_can_read_is_made_private(tmp_path, caplog):
    path = tmp_path / "token"
    path.write_text("kept\n")
    path.chmod(0o644)
    with caplog.at_level("WARNING", logger="rowpilot"):
        assert load_or_create_token(path) == "kept"
        assert load_or_create_token(path) == "kept"  # warned once: it is private now
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert [r.getMessage() for r in caplog.records] == [
        f"token file {path} was open to others (mode 0644): now 0600; delete it for a new "
        "token if it may have been read"
    ]
