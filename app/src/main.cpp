#include <cstdio>
int main() { std::puts("imulab"); return 0; }
