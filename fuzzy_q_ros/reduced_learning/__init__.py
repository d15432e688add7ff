"""Layer 3, learning in the reduced form (§3.2): a value function held as core and bases that learns eq. 7, grows
its ranks from the unrepresented updates and takes new antecedent sets by Method 2."""
