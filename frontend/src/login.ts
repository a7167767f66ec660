// One tap to log in: `rowpilot serve` prints the console's address with the operator token in
// the URL fragment (http://HOST:PORT/#token=TOKEN). A fragment never leaves the browser, so the
// token is not in any request line; the console takes it from there once, keeps it in local
// storage like a typed one, and removes it from the address bar (and from the history entry).

/** The token in a location hash ("#token=…", possibly among other `k=v` parts) and the hash
 * without it ("" when nothing else is left). */
export function splitTokenFragment(hash: string): { token: string | null; rest: string } {
  const params = new URLSearchParams(hash.replace(/^#/, ""));
  const token = params.get("token");
  if (token == null) return { token: null, rest: hash };
  params.delete("token");
  const rest = params.toString();
  return { token: token.trim() || null, rest: rest ? `#${rest}` : "" };
}

/** Take the token out of the address bar; returns it (null: the address had none). */
export function takeTokenFromAddress(): string | null {
  const { token, rest } = splitTokenFragment(location.hash);
  // The hash changes only when it had a token part (even an empty one): then it goes.
  if (rest !== location.hash) history.replaceState(history.state, "", location.pathname + location.search + rest);
  return token;
}
