// The `cow` command.
int main() { return 0; }
